//! Messages for a user's terminal.

/// `message` as one line: trimmed, line breaks joined by a space, every other control
/// character (a lone carriage return, an escape sequence's ESC) shown escaped, so that text
/// quoted from a damaged file can neither break the one-line promise nor drive the terminal.
pub fn one_line(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    for c in message.trim().chars() {
        match c {
            '\n' => out.push(' '),
            c if c.is_control() => out.extend(c.escape_default()),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[test]
    fn breaks_join_and_controls_are_escaped() {
        assert_eq!(
            one_line(" a\nb\r\u{1b}]0;x\u{7} "),
            "a b\\r\\u{1b}]0;x\\u{7}"
        );
        assert_eq!(one_line("µm ok"), "µm ok");
    }
}
