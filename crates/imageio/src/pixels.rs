//! Per-pixel views of an [`Image`]: channels, background colour, 8-bit RGB.

use crate::{Channel, Grid2, Image, Pixels};

impl Image {
    /// `width × height`.
    pub fn pixel_count(&self) -> u64 {
        u64::from(self.width) * u64::from(self.height)
    }

    /// Whether the image has one channel (grey), so that colour channels carry nothing.
    pub fn is_grey(&self) -> bool {
        matches!(self.pixels, Pixels::Gray8(_) | Pixels::Gray16(_))
    }

    /// The grey value of pixel `k` (row-major) in 0..=255 units; grey images only.
    fn grey_at(&self, k: usize) -> f32 {
        match &self.pixels {
            Pixels::Gray8(v) => v.get(k).map_or(0.0, |&s| f32::from(s)),
            Pixels::Gray16(v) => v.get(k).map_or(0.0, |&s| f32::from(s) / 257.0),
            Pixels::Rgb8(_) | Pixels::Rgb16(_) => self.rgb_at(k)[0],
        }
    }

    /// `[r, g, b]` of pixel `k` (row-major) in 0..=255 units.
    fn rgb_at(&self, k: usize) -> [f32; 3] {
        match &self.pixels {
            Pixels::Gray8(_) | Pixels::Gray16(_) => {
                let g = self.grey_at(k);
                [g, g, g]
            }
            Pixels::Rgb8(v) => match v.get(3 * k..3 * k + 3) {
                Some(p) => [f32::from(p[0]), f32::from(p[1]), f32::from(p[2])],
                None => [0.0; 3],
            },
            Pixels::Rgb16(v) => match v.get(3 * k..3 * k + 3) {
                Some(p) => [
                    f32::from(p[0]) / 257.0,
                    f32::from(p[1]) / 257.0,
                    f32::from(p[2]) / 257.0,
                ],
                None => [0.0; 3],
            },
        }
    }

    fn rows_cols(&self) -> (usize, usize) {
        (self.height as usize, self.width as usize)
    }

    /// One scalar channel as a `height × width` grid indexed `(row, col)`, in 0..=255 units.
    ///
    /// See [`Channel`] for the definition of each channel; 16-bit samples are divided by 257.
    pub fn channel(&self, ch: Channel) -> Grid2<f32> {
        let (rows, cols) = self.rows_cols();
        match ch {
            Channel::Gray if self.is_grey() => self.par_pixels(|p| p[0]),
            Channel::Gray => self
                .par_pixels(|[red, g, b]| (0.299 * red + 0.587 * g + 0.114 * b).clamp(0.0, 255.0)),
            Channel::R | Channel::G | Channel::B if self.is_grey() => self.par_pixels(|p| p[0]),
            Channel::R => self.par_pixels(|p| p[0]),
            Channel::G => self.par_pixels(|p| p[1]),
            Channel::B => self.par_pixels(|p| p[2]),
            Channel::Saturation if self.is_grey() => Grid2::new(rows, cols, 0.0),
            Channel::Saturation => self.par_pixels(|[red, g, b]| {
                let max = red.max(g).max(b);
                let min = red.min(g).min(b);
                if max > 0.0 {
                    255.0 * (max - min) / max
                } else {
                    0.0
                }
            }),
            Channel::BackgroundDistance => {
                let bg = self.background_colour();
                self.par_pixels(|p| {
                    let d2: f32 = (0..3).map(|i| (p[i] - bg[i]) * (p[i] - bg[i])).sum();
                    d2.sqrt().clamp(0.0, 255.0)
                })
            }
            Channel::LabL | Channel::LabA | Channel::LabB => {
                let which = match ch {
                    Channel::LabL => 0,
                    Channel::LabA => 1,
                    _ => 2,
                };
                self.par_pixels(|p| {
                    let lab = srgb_to_lab(p);
                    if which == 0 {
                        lab[0] * 2.55
                    } else {
                        lab[which] + 128.0
                    }
                })
            }
        }
    }

    /// The grid of `f([r, g, b])` over the pixels (grey pixels as `[g, g, g]`), in 0..=255
    /// units, computed by all cores with the sample format matched once.
    fn par_pixels(&self, f: impl Fn([f32; 3]) -> f32 + Sync + Send) -> Grid2<f32> {
        use rayon::prelude::*;
        let (rows, cols) = self.rows_cols();
        let n = rows * cols;
        const MIN: usize = 1 << 14;
        let v: Vec<f32> = match &self.pixels {
            Pixels::Gray8(v) if v.len() == n => v
                .par_iter()
                .with_min_len(MIN)
                .map(|&g| {
                    let g = f32::from(g);
                    f([g, g, g])
                })
                .collect(),
            Pixels::Gray16(v) if v.len() == n => v
                .par_iter()
                .with_min_len(MIN)
                .map(|&g| {
                    let g = f32::from(g) / 257.0;
                    f([g, g, g])
                })
                .collect(),
            Pixels::Rgb8(v) if v.len() == 3 * n => v
                .par_chunks_exact(3)
                .with_min_len(MIN)
                .map(|p| f([f32::from(p[0]), f32::from(p[1]), f32::from(p[2])]))
                .collect(),
            Pixels::Rgb16(v) if v.len() == 3 * n => v
                .par_chunks_exact(3)
                .with_min_len(MIN)
                .map(|p| {
                    f([
                        f32::from(p[0]) / 257.0,
                        f32::from(p[1]) / 257.0,
                        f32::from(p[2]) / 257.0,
                    ])
                })
                .collect(),
            // A sample buffer of the wrong length (not made by the loader): pixel by pixel,
            // missing samples reading as 0.
            _ => (0..n).map(|k| f(self.rgb_at(k))).collect(),
        };
        Grid2::from_vec(rows, cols, v).expect("one value per pixel")
    }

    /// A robust estimate of the background (slide) colour, `[r, g, b]` in 0..=255 units.
    ///
    /// Rule: take the frame of the outermost `t = max(1, min(width, height) / 50)` rows and
    /// columns and split it into its four sides (top rows, bottom rows, left columns, right
    /// columns, each a full-length strip `t` thick). For each side compute the per-channel
    /// median. The background is, per channel, the median of the four side medians (the
    /// mean of the middle two). Dust specks covering less than half of a side do not move
    /// that side's median, and tissue covering one whole side is outvoted by the other three.
    ///
    /// An image with no pixels gives white, `[255, 255, 255]`.
    pub fn background_colour(&self) -> [f32; 3] {
        let (rows, cols) = self.rows_cols();
        if rows == 0 || cols == 0 {
            return [255.0; 3];
        }
        let t = (rows.min(cols) / 50).max(1);
        let strip = |r0: usize, r1: usize, c0: usize, c1: usize| -> [f32; 3] {
            let mut vals: [Vec<f32>; 3] = Default::default();
            for r in r0..r1 {
                for c in c0..c1 {
                    let p = self.rgb_at(r * cols + c);
                    for i in 0..3 {
                        vals[i].push(p[i]);
                    }
                }
            }
            vals.map(|mut v| median(&mut v))
        };
        let sides = [
            strip(0, t, 0, cols),
            strip(rows - t, rows, 0, cols),
            strip(0, rows, 0, t),
            strip(0, rows, cols - t, cols),
        ];
        std::array::from_fn(|i| {
            let mut s = sides.map(|side| side[i]);
            s.sort_by(f32::total_cmp);
            0.5 * (s[1] + s[2])
        })
    }

    /// Interleaved 8-bit RGB (`3 × width × height` bytes), e.g. as the base of an overlay.
    ///
    /// Grey is replicated into the three channels; 16-bit samples are rounded from `v / 257`.
    pub fn to_rgb8(&self) -> Vec<u8> {
        let n = self.pixel_count() as usize;
        let to8 = |v: u16| ((u32::from(v) + 128) / 257) as u8;
        let mut out = Vec::with_capacity(3 * n);
        match &self.pixels {
            Pixels::Gray8(v) => out.extend(v.iter().flat_map(|&g| [g, g, g])),
            Pixels::Gray16(v) => out.extend(v.iter().flat_map(|&g| [to8(g); 3])),
            Pixels::Rgb8(v) => out.extend_from_slice(v),
            Pixels::Rgb16(v) => out.extend(v.iter().map(|&s| to8(s))),
        }
        out.resize(3 * n, 0);
        out
    }
}

/// Median of `v` (the upper median for an even count); 0 for an empty slice.
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f32::total_cmp).1
}

/// CIE 1976 L*a*b* of an sRGB colour given in 0..=255 units (IEC 61966-2-1 transfer curve,
/// Rec. 709 primaries, D65 reference white X = 0.95047, Z = 1.08883; CIE 15:2004 for the
/// f(t) of L*a*b*). Returns `[L*, a*, b*]`, L* in 0..=100.
pub fn srgb_to_lab(rgb: [f32; 3]) -> [f32; 3] {
    let lin = rgb.map(|v| {
        let v = f64::from(v.clamp(0.0, 255.0)) / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    });
    let [r, g, b] = lin;
    let x = (0.4124564 * r + 0.3575761 * g + 0.1804375 * b) / 0.95047;
    let y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
    let z = (0.0193339 * r + 0.1191920 * g + 0.9503041 * b) / 1.08883;
    let f = |t: f64| {
        const D: f64 = 6.0 / 29.0;
        if t > D * D * D {
            t.cbrt()
        } else {
            t / (3.0 * D * D) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [
        (116.0 * fy - 16.0) as f32,
        (500.0 * (fx - fy)) as f32,
        (200.0 * (fy - fz)) as f32,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rgb(width: u32, height: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> Image {
        let mut v = Vec::new();
        for y in 0..height {
            for x in 0..width {
                v.extend_from_slice(&f(x, y));
            }
        }
        Image {
            width,
            height,
            pixels: Pixels::Rgb8(v),
        }
    }

    #[test]
    fn lab_of_reference_colours() {
        // Published sRGB → CIELAB (D65) values, e.g. Bruce Lindbloom's calculator.
        let cases: [([f32; 3], [f32; 3]); 5] = [
            ([255.0, 255.0, 255.0], [100.0, 0.0, 0.0]),
            ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
            ([255.0, 0.0, 0.0], [53.24, 80.09, 67.20]),
            ([0.0, 0.0, 255.0], [32.30, 79.19, -107.86]),
            ([128.0, 128.0, 128.0], [53.59, 0.0, 0.0]),
        ];
        for (rgb, want) in cases {
            let got = srgb_to_lab(rgb);
            for k in 0..3 {
                assert!(
                    (got[k] - want[k]).abs() < 0.05,
                    "{rgb:?}: {got:?} vs {want:?}"
                );
            }
        }
        let im = rgb(1, 1, |_, _| [255, 0, 0]);
        assert!((im.channel(Channel::LabL)[(0, 0)] - 53.24 * 2.55).abs() < 0.2);
        assert!((im.channel(Channel::LabA)[(0, 0)] - (80.09 + 128.0)).abs() < 0.1);
        let grey = Image {
            width: 1,
            height: 1,
            pixels: Pixels::Gray8(vec![128]),
        };
        assert!((grey.channel(Channel::LabB)[(0, 0)] - 128.0).abs() < 0.01);
    }

    #[test]
    fn channels_of_one_colour_pixel() {
        let im = rgb(2, 2, |_, _| [200, 100, 50]);
        assert_eq!(im.channel(Channel::R)[(1, 1)], 200.0);
        assert_eq!(im.channel(Channel::G)[(0, 1)], 100.0);
        assert_eq!(im.channel(Channel::B)[(1, 0)], 50.0);
        let y = 0.299 * 200.0 + 0.587 * 100.0 + 0.114 * 50.0;
        assert!((im.channel(Channel::Gray)[(0, 0)] - y).abs() < 1e-3);
        assert!((im.channel(Channel::Saturation)[(0, 0)] - 255.0 * 150.0 / 200.0).abs() < 1e-3);
    }

    #[test]
    fn grid_is_row_major_rows_by_cols() {
        let im = rgb(3, 2, |x, y| [(10 * y + x) as u8, 0, 0]);
        let g = im.channel(Channel::R);
        assert_eq!(g.shape(), (2, 3));
        assert_eq!(g[(1, 2)], 12.0);
        assert_eq!(g[(0, 1)], 1.0);
    }

    #[test]
    fn sixteen_bit_is_divided_by_257() {
        let im = Image {
            width: 2,
            height: 1,
            pixels: Pixels::Gray16(vec![65535, 257 * 10]),
        };
        let g = im.channel(Channel::Gray);
        assert_eq!(g[(0, 0)], 255.0);
        assert_eq!(g[(0, 1)], 10.0);
        assert_eq!(im.channel(Channel::B)[(0, 1)], 10.0);
        assert_eq!(im.to_rgb8(), vec![255, 255, 255, 10, 10, 10]);
        let im = Image {
            width: 1,
            height: 1,
            pixels: Pixels::Rgb16(vec![65535, 0, 32896]),
        };
        assert_eq!(im.channel(Channel::R)[(0, 0)], 255.0);
        assert_eq!(im.to_rgb8(), vec![255, 0, 128]);
    }

    #[test]
    fn background_ignores_tissue_on_one_side_and_dust() {
        // 100×80 white-ish slide (250, 245, 240); a dark tissue band covers the whole
        // left side and a third of the width; dust specks on the top and bottom edges.
        let im = rgb(100, 80, |x, y| {
            if x < 35 {
                [120, 40, 60]
            } else if (y == 0 || y == 79) && x % 7 == 0 {
                [0, 0, 0]
            } else {
                [250, 245, 240]
            }
        });
        let bg = im.background_colour();
        assert_eq!(bg, [250.0, 245.0, 240.0], "{bg:?}");
        let d = im.channel(Channel::BackgroundDistance);
        assert_eq!(d[(40, 60)], 0.0);
        let tissue = ((130.0f32).powi(2) + 205.0f32.powi(2) + 180.0f32.powi(2))
            .sqrt()
            .min(255.0);
        assert_eq!(d[(40, 10)], tissue);
        assert_eq!(
            d[(0, 70)],
            255.0,
            "black dust is far from the slide colour, clamped"
        );
    }

    #[test]
    fn short_pixel_buffer_does_not_panic() {
        let im = Image {
            width: 3,
            height: 3,
            pixels: Pixels::Rgb8(vec![9; 5]),
        };
        for ch in Channel::ALL {
            let g = im.channel(ch);
            assert_eq!(g.shape(), (3, 3));
        }
        assert_eq!(im.to_rgb8().len(), 27);
        let empty = Image {
            width: 0,
            height: 0,
            pixels: Pixels::Gray8(vec![]),
        };
        assert_eq!(empty.background_colour(), [255.0; 3]);
    }
}
