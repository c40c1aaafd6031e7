//! Slice photographs as cameras, phones, scanners and image tools write them, generated here:
//! EXIF orientation in JPEG, PNG and TIFF; files cut short; alpha; grey, 16-bit and float;
//! CMYK; TIFF compressions. Each loads the way an image viewer shows it (with a note when the
//! stored pixels were changed), or is refused with one line naming the cause.

mod common;
use common::crc32;
use std::io::Cursor;

use eyeforge_imageio::{decode, decode_noted, Channel, Image, LoadOptions};
use tiff::encoder::{colortype, Compression, DeflateLevel, TiffEncoder};
use tiff::tags::Tag;

const W: u32 = 40;
const H: u32 = 20;

/// Light everywhere but a dark top-left quadrant: where it ends up shows the orientation.
fn pattern_rgb() -> Vec<u8> {
    (0..W * H)
        .flat_map(|i| {
            let (x, y) = (i % W, i / W);
            if x < W / 2 && y < H / 2 {
                [20u8, 40, 60]
            } else {
                [230, 220, 200]
            }
        })
        .collect()
}

/// The corner (0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left) that is dark.
fn dark_corner(img: &Image) -> usize {
    let g = img.channel(Channel::Gray);
    let (w, h) = (img.width as usize, img.height as usize);
    let at = |x: usize, y: usize| g[(y, x)];
    let corners = [at(2, 2), at(w - 3, 2), at(w - 3, h - 3), at(2, h - 3)];
    let (k, _) = corners
        .iter()
        .enumerate()
        .fold((0, f32::MAX), |b, (k, &v)| if v < b.1 { (k, v) } else { b });
    k
}

fn jpeg(rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    eyeforge_imageio::write_jpeg_rgb8(&mut out, W, H, rgb, 95).unwrap();
    out
}

/// A little-endian TIFF header with one IFD entry, Orientation = `o` (the EXIF payload).
fn exif_payload(o: u16) -> Vec<u8> {
    let mut exif = b"II*\0".to_vec();
    exif.extend(8u32.to_le_bytes());
    exif.extend(1u16.to_le_bytes());
    exif.extend([0x12, 0x01, 3, 0, 1, 0, 0, 0]);
    exif.extend(o.to_le_bytes());
    exif.extend([0, 0]);
    exif.extend(0u32.to_le_bytes());
    exif
}

fn jpeg_with_orientation(o: u16) -> Vec<u8> {
    let j = jpeg(&pattern_rgb());
    let mut body = b"Exif\0\0".to_vec();
    body.extend(exif_payload(o));
    let mut app1 = vec![0xFF, 0xE1];
    app1.extend(((body.len() + 2) as u16).to_be_bytes());
    app1.extend(body);
    let mut file = j[..2].to_vec();
    file.extend(app1);
    file.extend(&j[2..]);
    file
}

fn png_rgb(rgb: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    eyeforge_imageio::write_png_rgb8(&mut out, W, H, rgb).unwrap();
    out
}

/// A PNG with an eXIf chunk (orientation `o`) before its image data.
fn png_with_orientation(o: u16) -> Vec<u8> {
    let p = png_rgb(&pattern_rgb());
    let ihdr_end = 8 + 8 + 13 + 4;
    let data = exif_payload(o);
    let mut chunk = (data.len() as u32).to_be_bytes().to_vec();
    let mut typed = b"eXIf".to_vec();
    typed.extend(&data);
    chunk.extend(&typed);
    chunk.extend(crc32(&typed).to_be_bytes());
    let mut file = p[..ihdr_end].to_vec();
    file.extend(chunk);
    file.extend(&p[ihdr_end..]);
    file
}

fn tiff_rgb(compression: Compression, orientation: Option<u16>) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    let mut enc = TiffEncoder::new(&mut out)
        .unwrap()
        .with_compression(compression);
    let mut im = enc.new_image::<colortype::RGB8>(W, H).unwrap();
    if let Some(o) = orientation {
        im.encoder().write_tag(Tag::Orientation, o).unwrap();
    }
    im.write_data(&pattern_rgb()).unwrap();
    out.into_inner()
}

fn assert_one_line_error(bytes: &[u8], needle: &str, what: &str) {
    let e = decode(bytes, &LoadOptions::default())
        .err()
        .unwrap_or_else(|| panic!("{what}: loaded"));
    let m = e.to_string();
    assert!(!m.contains('\n') && m.contains(needle), "{what}: {m}");
}

/// Orientation 3 turns the picture half round, 6 a quarter clockwise, 8 a quarter
/// anticlockwise: the dark top-left quadrant goes to the corner a viewer shows it in, in
/// every format that carries the tag; `ignore_orientation` keeps the stored pixels.
#[test]
fn orientation_is_applied_in_jpeg_png_and_tiff() {
    for (o, corner, size) in [
        (1u16, 0, (W, H)),
        (3, 2, (W, H)),
        (6, 1, (H, W)),
        (8, 3, (H, W)),
    ] {
        let files = [
            ("jpeg", jpeg_with_orientation(o)),
            ("png", png_with_orientation(o)),
            ("tiff", tiff_rgb(Compression::Uncompressed, Some(o))),
        ];
        for (fmt, bytes) in files {
            let (img, notes) = decode_noted(&bytes, &LoadOptions::default()).unwrap();
            assert_eq!((img.width, img.height), size, "{fmt} orientation {o}");
            assert_eq!(dark_corner(&img), corner, "{fmt} orientation {o}");
            assert_eq!(
                notes.iter().any(|n| n.contains("orientation")),
                o != 1,
                "{fmt} orientation {o}: {notes:?}"
            );
            let kept = LoadOptions {
                ignore_orientation: true,
                ..LoadOptions::default()
            };
            let img = decode(&bytes, &kept).unwrap();
            assert_eq!(
                (img.width, img.height, dark_corner(&img)),
                (W, H, 0),
                "{fmt} {o} kept"
            );
        }
    }
}

/// A file cut short (an interrupted copy or upload) is refused, never filled with grey.
#[test]
fn truncated_files_are_refused() {
    let rgb = pattern_rgb();
    let bmp = {
        let img = image::RgbImage::from_raw(W, H, rgb.clone()).unwrap();
        let mut c = Cursor::new(Vec::new());
        img.write_to(&mut c, image::ImageFormat::Bmp).unwrap();
        c.into_inner()
    };
    for (fmt, whole) in [
        ("jpeg", jpeg(&rgb)),
        ("png", png_rgb(&rgb)),
        ("tiff", tiff_rgb(Compression::Lzw, None)),
        ("bmp", bmp),
    ] {
        assert!(
            decode(&whole, &LoadOptions::default()).is_ok(),
            "{fmt} whole"
        );
        for frac in [0.9, 0.6, 0.3] {
            let cut = &whole[..(whole.len() as f64 * frac) as usize];
            let e = decode(cut, &LoadOptions::default())
                .err()
                .unwrap_or_else(|| panic!("{fmt} cut to {frac} loaded"));
            let m = e.to_string();
            assert!(!m.contains('\n') && !m.is_empty(), "{fmt} {frac}: {m}");
        }
    }
}

/// Alpha is composited onto white and said; grey, 16-bit and float load at their depth.
#[test]
fn alpha_grey_sixteen_bit_and_float() {
    let enc = |img: image::DynamicImage, f: image::ImageFormat| {
        let mut c = Cursor::new(Vec::new());
        img.write_to(&mut c, f).unwrap();
        c.into_inner()
    };
    let rgba = image::RgbaImage::from_fn(W, H, |x, _| {
        image::Rgba([0, 0, 0, if x < 20 { 0 } else { 255 }])
    });
    let (img, notes) = decode_noted(
        &enc(rgba.into(), image::ImageFormat::Png),
        &LoadOptions::default(),
    )
    .unwrap();
    assert!(notes.iter().any(|n| n.contains("alpha")), "{notes:?}");
    let g = img.channel(Channel::Gray);
    assert!(
        g[(5, 5)] > 250.0 && g[(5, 35)] < 5.0,
        "transparent is white, opaque black"
    );

    let grey16 = image::ImageBuffer::from_fn(W, H, |x, _| image::Luma([(x * 1600) as u16]));
    for f in [image::ImageFormat::Png, image::ImageFormat::Tiff] {
        let img = decode(
            &enc(image::DynamicImage::ImageLuma16(grey16.clone()), f),
            &LoadOptions::default(),
        )
        .unwrap();
        assert!(img.is_grey(), "{f:?}");
        let g = img.channel(Channel::Gray);
        assert!(g[(0, 39)] > g[(0, 1)], "{f:?}: the ramp survives");
    }
    let rgb16 = image::ImageBuffer::from_fn(W, H, |x, _| image::Rgb([(x * 1600) as u16, 0, 65535]));
    let img = decode(
        &enc(
            image::DynamicImage::ImageRgb16(rgb16),
            image::ImageFormat::Tiff,
        ),
        &LoadOptions::default(),
    )
    .unwrap();
    assert!(!img.is_grey());

    // Float grey (ImageJ, scientific cameras) and float RGB both load.
    let mut c = Cursor::new(Vec::new());
    let data: Vec<f32> = (0..W * H).map(|i| (i % W) as f32 / W as f32).collect();
    TiffEncoder::new(&mut c)
        .unwrap()
        .write_image::<colortype::Gray32Float>(W, H, &data)
        .unwrap();
    let img = decode(&c.into_inner(), &LoadOptions::default()).unwrap();
    assert!(img.is_grey());
    let rgbf =
        image::Rgb32FImage::from_fn(W, H, |x, _| image::Rgb([x as f32 / W as f32, 0.5, 0.5]));
    let img = decode(
        &enc(
            image::DynamicImage::ImageRgb32F(rgbf),
            image::ImageFormat::Tiff,
        ),
        &LoadOptions::default(),
    )
    .unwrap();
    assert_eq!((img.width, img.height), (W, H));
}

/// CMYK (print workflows, some scanners) in JPEG and TIFF: loads with the dark quadrant dark,
/// or is refused naming CMYK.
#[test]
fn cmyk_jpeg_and_tiff() {
    // Dark: much black ink; light: little ink.
    let cmyk: Vec<u8> = (0..W * H)
        .flat_map(|i| {
            let (x, y) = (i % W, i / W);
            if x < W / 2 && y < H / 2 {
                [40u8, 40, 40, 220]
            } else {
                [10, 10, 20, 10]
            }
        })
        .collect();
    let mut j = Vec::new();
    jpeg_encoder::Encoder::new(&mut j, 95)
        .encode(&cmyk, W as u16, H as u16, jpeg_encoder::ColorType::Cmyk)
        .unwrap();
    let mut t = Cursor::new(Vec::new());
    TiffEncoder::new(&mut t)
        .unwrap()
        .write_image::<colortype::CMYK8>(W, H, &cmyk)
        .unwrap();
    for (fmt, bytes) in [("jpeg", j), ("tiff", t.into_inner())] {
        match decode(&bytes, &LoadOptions::default()) {
            Ok(img) => {
                assert_eq!((img.width, img.height), (W, H), "{fmt}");
                let g = img.channel(Channel::Gray);
                assert!(
                    g[(3, 3)] + 50.0 < g[(17, 37)],
                    "{fmt}: dark {} light {}",
                    g[(3, 3)],
                    g[(17, 37)]
                );
            }
            Err(e) => {
                let m = e.to_string();
                assert!(
                    m.to_lowercase().contains("cmyk") && !m.contains('\n'),
                    "{fmt}: {m}"
                );
            }
        }
    }
}

/// TIFF as scanners and slide software write it: LZW, Deflate and PackBits all load the same
/// pixels as the uncompressed file.
#[test]
fn tiff_compressions_load_alike() {
    let plain = decode(
        &tiff_rgb(Compression::Uncompressed, None),
        &LoadOptions::default(),
    )
    .unwrap();
    for (name, c) in [
        ("lzw", Compression::Lzw),
        ("deflate", Compression::Deflate(DeflateLevel::default())),
        ("packbits", Compression::Packbits),
    ] {
        let img = decode(&tiff_rgb(c, None), &LoadOptions::default()).unwrap();
        assert_eq!(img.to_rgb8(), plain.to_rgb8(), "{name}");
    }
}

/// Formats that are not read are refused by name.
#[test]
fn gif_is_refused_clearly() {
    // A minimal GIF header is enough for the format to be recognised.
    let gif = b"GIF89a\x02\x00\x02\x00\x00\x00\x00;".to_vec();
    assert_one_line_error(&gif, "unsupported", "gif");
}
