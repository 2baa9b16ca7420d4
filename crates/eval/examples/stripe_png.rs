//! Write the on-off difference of a laser-line pair with the found rows marked, as PNG:
//! `stripe_png N OUT.png`.
use vcane_core::image::GrayView;
use vcane_core::ranging::difference;
use vcane_core::spot::stripe::{StripeConfig, find_in_column_with};
use vcane_io::frames::{Channel, read_frame};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let dir = std::path::Path::new("../shared/data/laser-line");
    let off = read_frame(&dir.join(format!("sample{}-a-0.jpg", a[1])), Channel::LaserRed).unwrap();
    let on = read_frame(&dir.join(format!("sample{}-b-0.jpg", a[1])), Channel::LaserRed).unwrap();
    let (w, h) = (on.width, on.height);
    let off_luma = read_frame(&dir.join(format!("sample{}-a-0.jpg", a[1])), Channel::Luma).unwrap();
    let mut diff = vec![0u8; w * h];
    difference(
        &GrayView::packed(&on.data, w, h).unwrap(),
        &GrayView::packed(&off.data, w, h).unwrap(),
        &mut diff,
    );
    let view = GrayView::packed(&diff, w, h).unwrap();
    let mut rgb = image::RgbImage::new(w as u32, 2 * h as u32);
    let full = read_frame(&dir.join(format!("sample{}-b-0.jpg", a[1])), Channel::Luma).unwrap();
    for y in 0..h {
        for x in 0..w {
            let v = (diff[y * w + x] as u32 * 3).min(255) as u8;
            rgb.put_pixel(x as u32, y as u32, image::Rgb([v, v, v]));
            let g = full.data[y * w + x];
            rgb.put_pixel(x as u32, (y + h) as u32, image::Rgb([g, g, g]));
        }
    }
    for x in 0..w {
        let offv = GrayView::packed(&off_luma.data, w, h).unwrap();
        if let Some(p) = find_in_column_with(&view, Some(&offv), x, &StripeConfig::default()) {
            if x % 10 == 0 {
                eprintln!("x {x}: row {:.1} contrast {:.0}", p.row, p.contrast);
            }
            rgb.put_pixel(x as u32, p.row.round() as u32, image::Rgb([255, 0, 0]));
            rgb.put_pixel(x as u32, (p.row.round() as usize + h) as u32, image::Rgb([255, 0, 0]));
        } else {
            rgb.put_pixel(x as u32, 0, image::Rgb([0, 0, 255]));
        }
    }
    let big = image::imageops::resize(&rgb, 2 * w as u32, 4 * h as u32, image::imageops::FilterType::Nearest);
    big.save(&a[2]).unwrap();
}
