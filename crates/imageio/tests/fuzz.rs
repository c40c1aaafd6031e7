//! `decode` never panics, whatever the bytes.

use eyeforge_imageio::{decode, write_png_rgb8, ImageError, LoadOptions};
use proptest::prelude::*;

/// Small limit so that forged headers fail fast instead of allocating large buffers.
fn opts() -> LoadOptions {
    LoadOptions {
        max_pixels: 1 << 16,
        ..LoadOptions::default()
    }
}

fn valid_png() -> Vec<u8> {
    let (w, h) = (13u32, 7u32);
    let rgb: Vec<u8> = (0..w * h * 3).map(|k| (k * 37 % 251) as u8).collect();
    let mut buf = Vec::new();
    write_png_rgb8(&mut buf, w, h, &rgb).unwrap();
    buf
}

fn valid_bmp() -> Vec<u8> {
    let img =
        image::ImageBuffer::from_fn(9, 5, |x, y| image::Rgb([(x * 20) as u8, (y * 40) as u8, 3]));
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Bmp).unwrap();
    buf.into_inner()
}

fn valid_tiff() -> Vec<u8> {
    let img = image::ImageBuffer::from_fn(6, 4, |x, y| image::Luma([(x * 9000 + y) as u16]));
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Tiff).unwrap();
    buf.into_inner()
}

fn valid_jpeg() -> Vec<u8> {
    let rgb: Vec<u8> = (0..16 * 16 * 3).map(|k| (k * 13 % 256) as u8).collect();
    let mut buf = Vec::new();
    eyeforge_imageio::write_jpeg_rgb8(&mut buf, 16, 16, &rgb, 80).unwrap();
    buf
}

/// Decoding either succeeds with a consistent image or fails with a one-line message.
fn check(bytes: &[u8]) {
    match decode(bytes, &opts()) {
        Ok(im) => {
            assert!(im.width >= 2 && im.height >= 2);
            assert!(im.pixel_count() <= opts().max_pixels);
            assert_eq!(im.to_rgb8().len() as u64, 3 * im.pixel_count());
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.is_empty() && !msg.contains('\n'), "{msg:?}");
            assert!(
                !matches!(e, ImageError::Io { .. }),
                "no path, no io error: {e:?}"
            );
        }
    }
}

fn mutated(base: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let n = base.len();
    // Half of the cases keep the full length, so that flipped bytes deep in the data are reached.
    let cut = prop_oneof![Just(n), 0..=n];
    (prop::collection::vec((0..n, any::<u8>()), 0..8), cut).prop_map(move |(flips, cut)| {
        let mut v = base.clone();
        for (i, b) in flips {
            v[i] = b;
        }
        v.truncate(cut);
        v
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        check(&bytes);
    }

    #[test]
    fn arbitrary_bytes_after_a_signature(
        sig in prop::sample::select(vec![
            b"\x89PNG\r\n\x1a\n".to_vec(), b"BM".to_vec(), b"II*\0".to_vec(), b"MM\0*".to_vec(), vec![0xFF, 0xD8, 0xFF],
        ]),
        tail in prop::collection::vec(any::<u8>(), 0..512),
    ) {
        let mut bytes = sig;
        bytes.extend_from_slice(&tail);
        check(&bytes);
    }

    #[test]
    fn mutated_png(bytes in mutated(valid_png())) { check(&bytes); }

    #[test]
    fn mutated_bmp(bytes in mutated(valid_bmp())) { check(&bytes); }

    #[test]
    fn mutated_tiff(bytes in mutated(valid_tiff())) { check(&bytes); }

    #[test]
    fn mutated_jpeg(bytes in mutated(valid_jpeg())) { check(&bytes); }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// With the default 200 Mpx limit a forged header may pass the size check: decoding must
    /// still fail cleanly (and quickly) on the missing data.
    #[test]
    fn default_limits_on_mutated_headers(bytes in mutated(valid_png()), bmp in mutated(valid_bmp())) {
        for b in [&bytes, &bmp] {
            if let Err(e) = decode(b, &LoadOptions::default()) {
                prop_assert!(!e.to_string().contains('\n'));
            }
        }
    }
}

#[test]
fn unmutated_inputs_decode() {
    for b in [valid_png(), valid_bmp(), valid_tiff(), valid_jpeg()] {
        assert!(decode(&b, &opts()).is_ok());
    }
}
