//! 3. PLY: core3d_operators::map_writer::ply::{write_points, read_ply} vs ply-rs-bw 4.0.1
//! (the maintained fork of ply-rs, whose last release, 0.1.3, is from 2020).

use crate::harness::{pair, report, Rng};
use core3d_operators::map_writer::ply::{read_ply, write_points};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Ply, PropertyAccess, PropertyAccessResult, PropertyDef,
    PropertyType, ScalarType,
};
use ply_rs_bw::writer::Writer;
use std::hint::black_box;
use std::io::{BufWriter, Write};
use std::path::Path;

/// What the crate needs: an element type with per-property setters/getters by name.
#[derive(Clone, Copy, Default)]
struct Vertex {
    xyz: [f32; 3],
    rgb: [u8; 3],
}
impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex::default()
    }
    fn set_float(&mut self, name: &str, v: f32) -> PropertyAccessResult {
        match name {
            "x" => self.xyz[0] = v,
            "y" => self.xyz[1] = v,
            "z" => self.xyz[2] = v,
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
    fn set_uchar(&mut self, name: &str, v: u8) -> PropertyAccessResult {
        match name {
            "red" => self.rgb[0] = v,
            "green" => self.rgb[1] = v,
            "blue" => self.rgb[2] = v,
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        match name {
            "x" => Some(self.xyz[0]),
            "y" => Some(self.xyz[1]),
            "z" => Some(self.xyz[2]),
            _ => None,
        }
    }
    fn get_uchar(&self, name: &str) -> Option<u8> {
        match name {
            "red" => Some(self.rgb[0]),
            "green" => Some(self.rgb[1]),
            "blue" => Some(self.rgb[2]),
            _ => None,
        }
    }
}

/// The same file through the crate: the flat arrays core3d holds become a Vec<Vertex> first.
fn crate_write(path: &Path, xyz: &[f32], rgb: &[u8]) {
    let mut ply = Ply::<Vertex>::new();
    ply.header.encoding = Encoding::BinaryLittleEndian;
    ply.header.comments.push("core3d object map".to_string());
    let mut e = ElementDef::new("vertex".to_string());
    for a in ["x", "y", "z"] {
        e.properties.add(PropertyDef::new(a.to_string(), PropertyType::Scalar(ScalarType::Float)));
    }
    for c in ["red", "green", "blue"] {
        e.properties.add(PropertyDef::new(c.to_string(), PropertyType::Scalar(ScalarType::UChar)));
    }
    ply.header.elements.add(e);
    let verts: Vec<Vertex> = xyz
        .chunks_exact(3)
        .zip(rgb.chunks_exact(3))
        .map(|(p, c)| Vertex { xyz: [p[0], p[1], p[2]], rgb: [c[0], c[1], c[2]] })
        .collect();
    ply.payload.insert("vertex".to_string(), verts);
    let mut out = BufWriter::new(std::fs::File::create(path).unwrap());
    Writer::<Vertex>::new().write_ply(&mut out, &mut ply).unwrap();
    out.flush().unwrap();
}

fn core3d_write(path: &Path, xyz: &[f32], rgb: &[u8]) {
    let mut out = BufWriter::new(std::fs::File::create(path).unwrap());
    write_points(&mut out, xyz, rgb).unwrap();
    out.flush().unwrap();
}

/// Reads through the crate into the same shape core3d's reader returns.
fn crate_read(path: &Path) -> (Vec<[f32; 3]>, Vec<[u8; 3]>) {
    let mut f = std::fs::File::open(path).unwrap();
    let ply = Parser::<Vertex>::new().read_ply(&mut f).unwrap();
    let v = &ply.payload["vertex"];
    (v.iter().map(|p| p.xyz).collect(), v.iter().map(|p| p.rgb).collect())
}

pub fn run(runs: usize, dir: &Path) {
    println!("== 3. PLY: core3d_operators::map_writer::ply vs ply-rs-bw 4.0.1 ==");
    let n = 1_000_000;
    let mut rng = Rng(0x91A);
    let xyz: Vec<f32> = (0..3 * n).map(|_| (rng.f32() - 0.5) * 20.0).collect();
    let rgb: Vec<u8> = (0..3 * n).map(|_| rng.next_u32() as u8).collect();
    let a = dir.join("core3d.ply");
    let b = dir.join("plyrsbw.ply");
    core3d_write(&a, &xyz, &rgb);
    crate_write(&b, &xyz, &rgb);
    let ba = std::fs::read(&a).unwrap();
    let bb = std::fs::read(&b).unwrap();
    let header_end = |x: &[u8]| x.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    println!(
        "  files: core3d {} B, ply-rs-bw {} B; byte-identical: {}; headers identical: {}",
        ba.len(),
        bb.len(),
        ba == bb,
        ba[..header_end(&ba)] == bb[..header_end(&bb)]
    );
    if ba != bb {
        println!("  core3d header:\n{}", String::from_utf8_lossy(&ba[..header_end(&ba)]));
        println!("  ply-rs-bw header:\n{}", String::from_utf8_lossy(&bb[..header_end(&bb)]));
    }
    // Round trips, each reader on each writer's file; compare bit patterns.
    let want_v: Vec<[f32; 3]> = xyz.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    let want_c: Vec<[u8; 3]> = rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let bits = |v: &[[f32; 3]]| v.iter().flatten().map(|f| f.to_bits()).collect::<Vec<_>>();
    for (wname, path) in [("core3d", &a), ("ply-rs-bw", &b)] {
        let d = read_ply(path).unwrap();
        let (cv, cc) = crate_read(path);
        println!(
            "  file by {wname:<9}: core3d read_ply round-trips exactly: {}; ply-rs-bw read round-trips exactly: {}",
            bits(&d.vertices) == bits(&want_v) && d.colors == want_c,
            bits(&cv) == bits(&want_v) && cc == want_c
        );
    }
    // A file with double coordinates (as e.g. some mesh exporters write): core3d reads any
    // scalar type; the crate hands a double to set_double, which this Vertex does not take.
    {
        let p = dir.join("double.ply");
        let mut f = std::fs::File::create(&p).unwrap();
        write!(f, "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n").unwrap();
        for v in [1.0f64, 2.0, 3.0] {
            f.write_all(&v.to_le_bytes()).unwrap();
        }
        f.write_all(&[1, 2, 3]).unwrap();
        drop(f);
        let d = read_ply(&p).unwrap();
        let mut f = std::fs::File::open(&p).unwrap();
        let r = Parser::<Vertex>::new().read_ply(&mut f);
        let crate_xyz = r.as_ref().map(|ply| ply.payload["vertex"][0].xyz);
        println!(
            "  double-typed x,y,z: core3d reads {:?}; ply-rs-bw with this Vertex gives {:?} (needs a set_double too)",
            d.vertices[0], crate_xyz
        );
    }
    report(
        "write 1M points xyz float + rgb uchar (to file)",
        "ply-rs-bw",
        pair(runs, || core3d_write(&a, &xyz, &rgb), || crate_write(&b, &xyz, &rgb)),
    );
    report(
        "read 1M points (from file, page cache)",
        "ply-rs-bw",
        pair(
            runs,
            || {
                black_box(read_ply(&a).unwrap());
            },
            || {
                black_box(crate_read(&b));
            },
        ),
    );
}
