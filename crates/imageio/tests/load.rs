//! Loading every supported layout, and every kind of bad input.

mod common;
use common::crc32;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use eyeforge_imageio::{
    decode, load, write_png_gray8, write_png_rgb8, Channel, Image, ImageError, LoadOptions, Pixels,
};
use image::{ImageBuffer, Luma, LumaA, Rgb, Rgba};

fn opts() -> LoadOptions {
    LoadOptions::default()
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

/// A 5×3 RGB test pattern: r = 40x + 1, g = 50y + 2, b = 7.
fn pattern_rgb8() -> Vec<u8> {
    let mut v = Vec::new();
    for y in 0..3u8 {
        for x in 0..5u8 {
            v.extend_from_slice(&[40 * x + 1, 50 * y + 2, 7]);
        }
    }
    v
}

fn png_bytes_rgb8(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let mut buf = Vec::new();
    write_png_rgb8(&mut buf, width, height, rgb).unwrap();
    buf
}

fn save<P: image::PixelWithColorType<Subpixel = S> + image::Pixel<Subpixel = S>, S>(
    dir: &Path,
    name: &str,
    img: &ImageBuffer<P, Vec<S>>,
) -> PathBuf
where
    S: image::Primitive,
    [S]: image::EncodableLayout,
{
    let p = dir.join(name);
    img.save(&p).unwrap();
    p
}

#[test]
fn rgb8_png_round_trips_exactly() {
    let d = tmp();
    let p = d.path().join("pattern.png");
    std::fs::write(&p, png_bytes_rgb8(5, 3, &pattern_rgb8())).unwrap();
    let im = load(&p, &opts()).unwrap();
    assert_eq!((im.width, im.height), (5, 3));
    assert_eq!(im.pixels, Pixels::Rgb8(pattern_rgb8()));
    assert_eq!(im.to_rgb8(), pattern_rgb8());
    let r = im.channel(Channel::R);
    assert_eq!(r.shape(), (3, 5));
    assert_eq!(r[(2, 4)], 161.0);
    assert_eq!(im.channel(Channel::G)[(2, 4)], 102.0);
    assert_eq!(im.pixel_count(), 15);
}

#[test]
fn grey8_png_loads_as_gray8() {
    let d = tmp();
    let img = ImageBuffer::from_fn(4, 3, |x, y| Luma([(x * 10 + y) as u8]));
    let p = save(d.path(), "g.png", &img);
    let im = load(&p, &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Gray8(img.into_raw()));
    assert_eq!(im.channel(Channel::Gray)[(2, 3)], 32.0);
    assert_eq!(im.channel(Channel::R)[(2, 3)], 32.0);
    assert_eq!(im.channel(Channel::Saturation)[(2, 3)], 0.0);
}

#[test]
fn sixteen_bit_png_grey_and_rgb() {
    let d = tmp();
    let g = ImageBuffer::from_fn(3, 2, |x, y| Luma([(x * 20000 + y * 3) as u16]));
    let im = load(&save(d.path(), "g16.png", &g), &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Gray16(g.into_raw()));
    assert!((im.channel(Channel::Gray)[(1, 2)] - 40003.0 / 257.0).abs() < 1e-3);

    let c = ImageBuffer::from_fn(3, 2, |x, y| {
        Rgb([(x * 20000) as u16, (y * 65535) as u16, 257])
    });
    let im = load(&save(d.path(), "c16.png", &c), &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Rgb16(c.into_raw()));
    let g = im.channel(Channel::G);
    assert_eq!(g[(1, 0)], 255.0);
    assert_eq!(im.channel(Channel::B)[(0, 0)], 1.0);
}

#[test]
fn sixteen_bit_tiff_grey_and_rgb() {
    let d = tmp();
    let g = ImageBuffer::from_fn(4, 3, |x, y| Luma([(x * 1000 + y * 7 + 1) as u16]));
    let im = load(&save(d.path(), "g16.tif", &g), &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Gray16(g.into_raw()));

    let c = ImageBuffer::from_fn(4, 3, |x, y| Rgb([(x * 1000) as u16, (y * 9) as u16, 65535]));
    let im = load(&save(d.path(), "c16.tiff", &c), &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Rgb16(c.into_raw()));
    assert_eq!(im.channel(Channel::B)[(2, 3)], 255.0);
}

#[test]
fn alpha_is_composited_over_white() {
    let d = tmp();
    let img = ImageBuffer::from_fn(2, 2, |x, _| {
        if x == 0 {
            Rgba([0u8, 0, 200, 0])
        } else {
            Rgba([10, 20, 30, 255])
        }
    });
    let im = load(&save(d.path(), "a.png", &img), &opts()).unwrap();
    assert_eq!(
        im.pixels,
        Pixels::Rgb8(vec![255, 255, 255, 10, 20, 30, 255, 255, 255, 10, 20, 30])
    );

    let img = ImageBuffer::from_fn(2, 2, |_, _| LumaA([0u8, 128]));
    let im = load(&save(d.path(), "la.png", &img), &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Gray8(vec![127; 4]));
}

/// A colour paletted PNG (written with the png crate: PNG colour type 3).
#[test]
fn paletted_png_loads_as_rgb() {
    let mut buf = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut buf, 4, 2);
        enc.set_color(png::ColorType::Indexed);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_palette(vec![255, 0, 0, 0, 255, 0, 0, 0, 255]);
        let mut w = enc.write_header().unwrap();
        w.write_image_data(&[0, 1, 2, 0, 2, 2, 1, 0]).unwrap();
    }
    assert_eq!(buf[25], 3, "the file really is indexed");
    let im = decode(&buf, &opts()).unwrap();
    let expect = [
        [255, 0, 0],
        [0, 255, 0],
        [0, 0, 255],
        [255, 0, 0],
        [0, 0, 255],
        [0, 0, 255],
        [0, 255, 0],
        [255, 0, 0],
    ];
    assert_eq!(im.pixels, Pixels::Rgb8(expect.concat()));
    assert_eq!(im.channel(Channel::Saturation)[(1, 3)], 255.0);
}

/// A grey paletted 2-bit PNG decodes to grey.
#[test]
fn grey_paletted_png_loads_as_gray8() {
    let mut buf = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut buf, 4, 2);
        enc.set_color(png::ColorType::Indexed);
        enc.set_depth(png::BitDepth::Two);
        enc.set_palette(vec![0, 0, 0, 90, 90, 90, 180, 180, 180, 255, 255, 255]);
        let mut w = enc.write_header().unwrap();
        // Indices 0 1 2 3 / 3 2 1 0, four 2-bit pixels per byte.
        w.write_image_data(&[0b0001_1011, 0b1110_0100]).unwrap();
    }
    let im = decode(&buf, &opts()).unwrap();
    assert_eq!(
        im.pixels,
        Pixels::Gray8(vec![0, 90, 180, 255, 255, 180, 90, 0])
    );
}

/// A hand-made 8-bit paletted BMP, 3×2, with a colour palette; rows are stored bottom-up
/// and padded to 4 bytes.
fn paletted_bmp() -> Vec<u8> {
    let (w, h) = (3u32, 2u32);
    let palette: [[u8; 4]; 3] = [[0, 0, 255, 0], [0, 255, 0, 0], [255, 0, 0, 0]]; // BGRA: red, green, blue
    let row_len = 4; // 3 bytes padded to 4
    let data_off = 14 + 40 + 4 * palette.len() as u32;
    let size = data_off + row_len * h;
    let mut b = Vec::new();
    b.extend_from_slice(b"BM");
    b.extend_from_slice(&size.to_le_bytes());
    b.extend_from_slice(&[0; 4]);
    b.extend_from_slice(&data_off.to_le_bytes());
    b.extend_from_slice(&40u32.to_le_bytes());
    b.extend_from_slice(&(w as i32).to_le_bytes());
    b.extend_from_slice(&(h as i32).to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&8u16.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes()); // BI_RGB
    b.extend_from_slice(&(row_len * h).to_le_bytes());
    b.extend_from_slice(&2835i32.to_le_bytes());
    b.extend_from_slice(&2835i32.to_le_bytes());
    b.extend_from_slice(&(palette.len() as u32).to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    for p in palette {
        b.extend_from_slice(&p);
    }
    // Bottom row first: (row 1) blue green red, then (row 0) red green blue.
    b.extend_from_slice(&[2, 1, 0, 0]);
    b.extend_from_slice(&[0, 1, 2, 0]);
    b
}

#[test]
fn paletted_bmp_by_hand() {
    let im = decode(&paletted_bmp(), &opts()).unwrap();
    assert_eq!((im.width, im.height), (3, 2));
    let expect = [
        [255, 0, 0],
        [0, 255, 0],
        [0, 0, 255],
        [0, 0, 255],
        [0, 255, 0],
        [255, 0, 0],
    ];
    assert_eq!(im.pixels, Pixels::Rgb8(expect.concat()));
}

#[test]
fn real_paletted_bmp_gourd() {
    let p = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../levelset/tests/data/drlse-demo/gourd.bmp"
    ));
    let im = load(p, &opts()).unwrap();
    assert_eq!((im.width, im.height), (77, 59));
    let Pixels::Gray8(grey) = &im.pixels else {
        panic!("gourd.bmp is grey, got {:?}", im.pixels)
    };
    let r = im.channel(Channel::R);
    let g = im.channel(Channel::Gray);
    assert_eq!(r.as_slice(), g.as_slice());
    for (k, &v) in grey.iter().enumerate() {
        assert_eq!(r.as_slice()[k], f32::from(v));
    }
    // Not a constant image: there is something to segment.
    let (lo, hi) = grey
        .iter()
        .fold((255, 0), |(lo, hi), &v| (v.min(lo), v.max(hi)));
    assert!(hi - lo > 50, "{lo}..{hi}");
}

#[test]
fn jpeg_and_bmp_rgb_load() {
    let d = tmp();
    let img = ImageBuffer::from_fn(16, 8, |x, y| Rgb([(x * 16) as u8, (y * 30) as u8, 128]));
    let im = load(&save(d.path(), "c.bmp", &img), &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Rgb8(img.clone().into_raw()));
    let im = load(&save(d.path(), "c.jpg", &img), &opts()).unwrap();
    let Pixels::Rgb8(v) = &im.pixels else {
        panic!("{:?}", im.pixels)
    };
    let err = v
        .iter()
        .zip(img.as_raw())
        .map(|(&a, &b)| (i32::from(a) - i32::from(b)).abs())
        .max()
        .unwrap();
    assert!(err < 40, "jpeg error {err}");
}

#[test]
fn format_comes_from_content_not_extension() {
    let d = tmp();
    let p = d.path().join("actually-a-png.jpg");
    std::fs::write(&p, png_bytes_rgb8(5, 3, &pattern_rgb8())).unwrap();
    assert_eq!(
        load(&p, &opts()).unwrap().pixels,
        Pixels::Rgb8(pattern_rgb8())
    );
    let p = d.path().join("no_extension");
    std::fs::write(&p, paletted_bmp()).unwrap();
    assert_eq!(load(&p, &opts()).unwrap().width, 3);
}

#[test]
fn gray8_writer_round_trips() {
    let mut buf = Vec::new();
    let v: Vec<u8> = (0..12).map(|k| k * 20).collect();
    write_png_gray8(&mut buf, 4, 3, &v).unwrap();
    let im = decode(&buf, &opts()).unwrap();
    assert_eq!(im.pixels, Pixels::Gray8(v));
}

// ---------- bad inputs ----------

fn assert_names_file(e: &ImageError, p: &Path) {
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("{}: ", p.display())), "{msg}");
    assert!(!msg.contains('\n'), "{msg}");
}

#[test]
fn nonexistent_file() {
    let p = Path::new("/nonexistent/dir/scan.png");
    let e = load(p, &opts()).unwrap_err();
    assert!(
        matches!(&e, ImageError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound),
        "{e:?}"
    );
    assert_names_file(&e, p);
    assert!(e.to_string().contains("cannot read file"));
}

#[test]
fn directory_is_an_io_error() {
    let d = tmp();
    let e = load(d.path(), &opts()).unwrap_err();
    assert!(matches!(e, ImageError::Io { .. }), "{e:?}");
}

#[test]
fn text_file() {
    let d = tmp();
    let p = d.path().join("notes.png");
    std::fs::write(&p, "this is not an image\n").unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImageError::UnsupportedFormat { .. }), "{e:?}");
    assert_names_file(&e, &p);
}

#[test]
fn empty_file() {
    let d = tmp();
    let p = d.path().join("empty.png");
    std::fs::write(&p, b"").unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImageError::Decode { .. }), "{e:?}");
    assert_names_file(&e, &p);
    assert!(e.to_string().contains("empty"), "{e}");
    assert!(matches!(
        decode(&[], &opts()),
        Err(ImageError::Decode { path: None, .. })
    ));
}

fn big_png() -> Vec<u8> {
    let (w, h) = (64u32, 48u32);
    let rgb: Vec<u8> = (0..w * h * 3)
        .map(|k| (k.wrapping_mul(2_654_435_761) >> 24) as u8)
        .collect();
    png_bytes_rgb8(w, h, &rgb)
}

#[test]
fn truncated_png() {
    let d = tmp();
    let bytes = big_png();
    let p = d.path().join("scan.png");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImageError::Decode { .. }), "{e:?}");
    assert_names_file(&e, &p);
    assert!(
        e.to_string()
            .starts_with(&format!("{}: cannot decode image: ", p.display())),
        "{e}"
    );
}

#[test]
fn corrupt_png() {
    let d = tmp();
    let mut bytes = big_png();
    // Overwrite the middle of the compressed data (IDAT) with garbage.
    let n = bytes.len();
    for b in &mut bytes[n / 3..n / 3 + 64] {
        *b = 0xA5;
    }
    let p = d.path().join("corrupt.png");
    std::fs::write(&p, &bytes).unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImageError::Decode { .. }), "{e:?}");
    assert_names_file(&e, &p);
}

/// A well-formed PNG whose header claims `width × height` RGB pixels, with a tiny IDAT
/// (a few bytes of zlib data) and IEND: what a forged upload would look like.
fn forged_png_header(width: u32, height: u32) -> Vec<u8> {
    fn chunk(b: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        b.extend_from_slice(&(data.len() as u32).to_be_bytes());
        b.extend_from_slice(&body);
        b.extend_from_slice(&crc32(&body).to_be_bytes());
    }
    let mut b = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut b, b"IHDR", &ihdr);
    chunk(
        &mut b,
        b"IDAT",
        &[0x78, 0x9c, 0x63, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01],
    );
    chunk(&mut b, b"IEND", &[]);
    b
}

#[test]
fn tiny_images_are_rejected() {
    let d = tmp();
    let one = ImageBuffer::from_fn(1, 1, |_, _| Luma([7u8]));
    let p = save(d.path(), "dot.png", &one);
    let e = load(&p, &opts()).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::TooSmall {
                width: 1,
                height: 1,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        format!(
            "{}: image is 1×1 pixels; at least 2×2 is needed",
            p.display()
        )
    );

    let line = ImageBuffer::from_fn(9, 1, |_, _| Luma([7u8]));
    let e = load(&save(d.path(), "line.png", &line), &opts()).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::TooSmall {
                width: 9,
                height: 1,
                ..
            }
        ),
        "{e:?}"
    );

    // 0×0: the PNG decoder itself refuses a zero dimension in the header (a decode error).
    let p = d.path().join("zero.png");
    std::fs::write(&p, forged_png_header(0, 0)).unwrap();
    let e = load(&p, &opts()).unwrap_err();
    assert!(matches!(e, ImageError::Decode { .. }), "{e:?}");
    assert_names_file(&e, &p);
    // A 0×0 BMP: the BMP decoder refuses it too (as an unsupported feature); never an Ok.
    let mut bmp = paletted_bmp();
    bmp[18..22].copy_from_slice(&0i32.to_le_bytes());
    bmp[22..26].copy_from_slice(&0i32.to_le_bytes());
    let e = decode(&bmp, &opts()).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::TooSmall { .. }
                | ImageError::Decode { .. }
                | ImageError::UnsupportedFormat { .. }
        ),
        "{e:?}"
    );
    // A 1×1 BMP reaches our own check.
    let mut bmp = paletted_bmp();
    bmp[18..22].copy_from_slice(&1i32.to_le_bytes());
    bmp[22..26].copy_from_slice(&1i32.to_le_bytes());
    let e = decode(&bmp, &opts()).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::TooSmall {
                width: 1,
                height: 1,
                path: None
            }
        ),
        "{e:?}"
    );
}

#[test]
fn above_max_pixels() {
    let d = tmp();
    let p = d.path().join("scan.png");
    std::fs::write(&p, big_png()).unwrap();
    let small = LoadOptions {
        max_pixels: 1000,
        ..LoadOptions::default()
    };
    let e = load(&p, &small).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::TooLarge {
                width: 64,
                height: 48,
                limit: 1000,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        format!(
            "{}: image is 64×48 = 3072 px, above the limit of 1000 px (raise it with --max-pixels)",
            p.display()
        )
    );
    // Exactly at the limit is fine.
    assert!(load(
        &p,
        &LoadOptions {
            max_pixels: 64 * 48,
            ..LoadOptions::default()
        }
    )
    .is_ok());
}

#[test]
fn above_the_memory_budget() {
    let d = tmp();
    let p = d.path().join("scan.png");
    std::fs::write(&p, big_png()).unwrap();
    // 64 × 48 px at 32 bytes each is 98 304 bytes.
    let budget = |available_bytes| LoadOptions {
        memory: Some(eyeforge_imageio::MemoryBudget {
            available_bytes,
            bytes_per_pixel: 32,
        }),
        ..LoadOptions::default()
    };
    let e = load(&p, &budget(50_000)).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::OutOfMemory {
                width: 64,
                height: 48,
                need_bytes: 98_304,
                available_bytes: 50_000,
                ..
            }
        ),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("{}: image is 64×48", p.display())),
        "{msg}"
    );
    assert!(msg.contains("downscale"), "{msg}");
    assert!(load(&p, &budget(98_304)).is_ok());
    // A forged header asking for 10000×10000 (3.2 GB at 32 bytes a pixel) is refused by the
    // budget before any decoding.
    let e = decode(&forged_png_header(10000, 10000), &budget(1 << 30)).unwrap_err();
    assert!(matches!(e, ImageError::OutOfMemory { .. }), "{e:?}");
}

#[test]
fn forged_header_is_rejected_before_allocation() {
    // 20000×20000 RGB would need 1.2 GB; the header alone must be enough to refuse it.
    let e = decode(&forged_png_header(20000, 20000), &opts()).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::TooLarge {
                width: 20000,
                height: 20000,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "image is 20000×20000 = 400 Mpx, above the limit of 200 Mpx (raise it with --max-pixels)"
    );
    // The largest PNG header: still refused, still no panic.
    let e = decode(&forged_png_header(0x7FFF_FFFF, 0x7FFF_FFFF), &opts()).unwrap_err();
    assert!(
        matches!(e, ImageError::TooLarge { .. } | ImageError::Decode { .. }),
        "{e:?}"
    );
    // The same for BMP: a 30000×30000 header on a 3×2 file.
    let mut bmp = paletted_bmp();
    bmp[18..22].copy_from_slice(&30000i32.to_le_bytes());
    bmp[22..26].copy_from_slice(&30000i32.to_le_bytes());
    let e = decode(&bmp, &opts()).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::TooLarge {
                width: 30000,
                height: 30000,
                ..
            }
        ),
        "{e:?}"
    );
    // Under the limit but with no data: a decode error, not a hang or a panic.
    let e = decode(&forged_png_header(3000, 2000), &opts()).unwrap_err();
    assert!(matches!(e, ImageError::Decode { .. }), "{e:?}");
}

#[test]
fn writers_check_dimensions() {
    let mut buf = Vec::new();
    let e = write_png_rgb8(&mut buf, 4, 4, &[0; 47]).unwrap_err();
    assert!(
        matches!(
            e,
            ImageError::DimensionMismatch {
                width: 4,
                height: 4,
                channels: 3,
                actual: 47
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "pixel buffer has 47 values but 4×4×3 = 48 are needed"
    );
    assert!(matches!(
        write_png_gray8(&mut buf, 4, 4, &[0; 15]),
        Err(ImageError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        eyeforge_imageio::write_jpeg_rgb8(&mut buf, 2, 2, &[0; 11], 90),
        Err(ImageError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        write_png_gray8(&mut buf, 0, 0, &[]),
        Err(ImageError::Encode { .. })
    ));
    assert!(matches!(
        eyeforge_imageio::write_jpeg_rgb8(&mut buf, 70000, 1, &vec![0; 210000], 90),
        Err(ImageError::Encode { .. })
    ));
}

#[test]
fn jpeg_roundtrip_adds_bounded_artefacts() {
    let (w, h) = (32u32, 24u32);
    let rgb: Vec<u8> = (0..w * h)
        .flat_map(|k| {
            let (x, y) = (k % w, k / w);
            [(x * 8) as u8, (y * 10) as u8, 200]
        })
        .collect();
    let hi = eyeforge_imageio::jpeg_roundtrip_rgb8(w, h, &rgb, 95).unwrap();
    let lo = eyeforge_imageio::jpeg_roundtrip_rgb8(w, h, &rgb, 5).unwrap();
    assert_eq!(hi.len(), rgb.len());
    let mae = |v: &[u8]| {
        v.iter()
            .zip(&rgb)
            .map(|(&a, &b)| f64::from((i32::from(a) - i32::from(b)).abs()))
            .sum::<f64>()
            / rgb.len() as f64
    };
    assert!(mae(&hi) < 3.0, "{}", mae(&hi));
    assert!(mae(&lo) > mae(&hi), "{} vs {}", mae(&lo), mae(&hi));
    // A JPEG file written by write_jpeg_rgb8 loads through decode.
    let mut buf = Vec::new();
    eyeforge_imageio::write_jpeg_rgb8(Cursor::new(&mut buf), w, h, &rgb, 0).unwrap();
    let im: Image = decode(&buf, &opts()).unwrap();
    assert_eq!((im.width, im.height), (w, h));
}

#[test]
fn channel_names() {
    for ch in Channel::ALL {
        let s = ch.to_string();
        assert_eq!(s.parse::<Channel>().unwrap(), ch);
        assert_eq!(serde_json::to_string(&ch).unwrap(), format!("\"{s}\""));
        assert_eq!(
            serde_json::from_str::<Channel>(&format!("\"{s}\"")).unwrap(),
            ch
        );
    }
    assert_eq!(
        Channel::BackgroundDistance.to_string(),
        "background_distance"
    );
    let e = "grey".parse::<Channel>().unwrap_err();
    assert!(e.to_string().starts_with("unknown channel \"grey\""), "{e}");
}
