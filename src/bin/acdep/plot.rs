//! `acdep run --plot`: a PNG of the particle trajectories over the final `|E|^2` map (log scale;
//! `"dns"` only, the `"dipole"` model has no field solution) with the final particles outlined.
//! A minimal PNG writer (8-bit RGB, zlib "stored" blocks, CRC-32 and Adler-32 by hand): a plot
//! crate would pull in a font and raster stack for one image, and an uncompressed PNG is valid.

use acdep::Simulation;

const SIZE: usize = 640;

/// Draws the plot and writes it to `path`.
pub fn write(sim: &Simulation, trajectories: &[Vec<(f64, f64)>], path: &str) -> Result<(), String> {
    let cfg = sim.case().config();
    let (w, h) = (cfg.domain.width, cfg.domain.height);
    let (px, py) = if w >= h {
        (SIZE, ((SIZE as f64) * h / w).round().max(1.0) as usize)
    } else {
        (((SIZE as f64) * w / h).round().max(1.0) as usize, SIZE)
    };
    let mut img = vec![255u8; px * py * 3];
    // Pixel of a point (m); y up.
    let to_px = |x: f64, y: f64| ((x / w + 0.5) * px as f64, (0.5 - y / h) * py as f64);
    let (nx, ny) = sim.case().grid_cells();
    let mut e2 = vec![0.0; nx * ny];
    if sim.field_magnitude_squared(&mut e2).is_some() {
        let logs: Vec<f64> = e2.iter().map(|v| (v.max(1e-300)).log10()).collect();
        let finite = logs.iter().copied().filter(|v| v.is_finite());
        let hi = finite.clone().fold(f64::NEG_INFINITY, f64::max);
        let lo = (hi - 2.0).max(finite.fold(f64::INFINITY, f64::min));
        for j in 0..py {
            for i in 0..px {
                let ci = ((i as f64 + 0.5) / px as f64 * nx as f64) as usize;
                let cj = ((1.0 - (j as f64 + 0.5) / py as f64) * ny as f64) as usize;
                let v = logs[cj.min(ny - 1) * nx + ci.min(nx - 1)];
                let s = ((v - lo) / (hi - lo).max(1e-12)).clamp(0.0, 1.0);
                let c = colormap(s);
                img[(j * px + i) * 3..(j * px + i) * 3 + 3].copy_from_slice(&c);
            }
        }
    }
    let put = |x: f64, y: f64, c: [u8; 3], img: &mut Vec<u8>| {
        let (i, j) = (x.round() as i64, y.round() as i64);
        if i >= 0 && j >= 0 && (i as usize) < px && (j as usize) < py {
            let k = (j as usize * px + i as usize) * 3;
            img[k..k + 3].copy_from_slice(&c);
        }
    };
    let palette = [
        [230, 30, 30],
        [30, 90, 230],
        [20, 160, 60],
        [200, 120, 0],
        [150, 0, 150],
    ];
    for (n, tr) in trajectories.iter().enumerate() {
        let c = palette[n % palette.len()];
        for seg in tr.windows(2) {
            let (a, b) = (to_px(seg[0].0, seg[0].1), to_px(seg[1].0, seg[1].1));
            let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)] {
                    put(
                        a.0 + t * (b.0 - a.0) + dx,
                        a.1 + t * (b.1 - a.1) + dy,
                        c,
                        &mut img,
                    );
                }
            }
        }
    }
    for (n, (p, pc)) in sim.particles().iter().zip(&cfg.particles).enumerate() {
        let c = palette[n % palette.len()];
        let (cx, cy) = to_px(p.x, p.y);
        let r = pc.radius / w * px as f64;
        let steps = (8.0 * r).ceil().max(16.0) as usize;
        for s in 0..steps {
            let t = s as f64 / steps as f64 * std::f64::consts::TAU;
            put(cx + r * t.cos(), cy + r * t.sin(), [0, 0, 0], &mut img);
            put(
                cx + (r - 1.0) * t.cos(),
                cy + (r - 1.0) * t.sin(),
                c,
                &mut img,
            );
        }
        // Orientation mark: a radius at the particle's angle.
        for s in 0..(r as usize) {
            put(
                cx + s as f64 * p.angle.cos(),
                cy - s as f64 * p.angle.sin(),
                [0, 0, 0],
                &mut img,
            );
        }
    }
    std::fs::write(path, encode_png(px, py, &img)).map_err(|e| format!("cannot write {path}: {e}"))
}

/// A dark-blue -> teal -> yellow ramp.
fn colormap(s: f64) -> [u8; 3] {
    let stops = [
        (0.0, [40.0, 20.0, 90.0]),
        (0.5, [30.0, 150.0, 140.0]),
        (1.0, [250.0, 230.0, 40.0]),
    ];
    let (a, b) = if s < 0.5 {
        (stops[0], stops[1])
    } else {
        (stops[1], stops[2])
    };
    let t = (s - a.0) / (b.0 - a.0);
    std::array::from_fn(|k| (a.1[k] + t * (b.1[k] - a.1[k])).round() as u8)
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// 8-bit RGB PNG with an uncompressed (stored-block) zlib stream.
pub fn encode_png(w: usize, h: usize, rgb: &[u8]) -> Vec<u8> {
    let mut raw = Vec::with_capacity((w * 3 + 1) * h);
    for row in rgb.chunks(w * 3) {
        raw.push(0); // filter: none
        raw.extend_from_slice(row);
    }
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65_535).collect();
    for (k, b) in blocks.iter().enumerate() {
        z.push((k + 1 == blocks.len()) as u8);
        z.extend_from_slice(&(b.len() as u16).to_le_bytes());
        z.extend_from_slice(&(!(b.len() as u16)).to_le_bytes());
        z.extend_from_slice(b);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + x as u32) % 65_521;
        b = (b + a) % 65_521;
    }
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut out = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    let mut ihdr = vec![];
    ihdr.extend_from_slice(&(w as u32).to_be_bytes());
    ihdr.extend_from_slice(&(h as u32).to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", &[]);
    out
}
