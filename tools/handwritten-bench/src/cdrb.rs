//! 2. ROS 2 CDR: core3d_recording::sensor::decode::decode (on core3d's CdrReader) vs the
//! `cdr` crate (serde). Messages are laid out here by hand from the CDR rules, independently
//! of both readers.

use crate::harness::{pair, report};
use core3d_recording::sensor::decode::{decode, ImagePixels, SensorMessage};
use serde::{Deserialize, Serialize};
use std::hint::black_box;

/// A CDR (XCDR1) writer: 4-byte encapsulation header, then fields aligned to their size
/// counted from the end of the header.
struct W {
    b: Vec<u8>,
    le: bool,
}
impl W {
    fn new(le: bool) -> Self {
        W { b: vec![0, le as u8, 0, 0], le }
    }
    fn align(&mut self, n: usize) {
        while (self.b.len() - 4) % n != 0 {
            self.b.push(0);
        }
    }
    fn raw<const N: usize>(&mut self, mut bytes: [u8; N]) {
        self.align(N);
        if !self.le {
            bytes.reverse();
        }
        self.b.extend_from_slice(&bytes);
    }
    fn u8(&mut self, v: u8) {
        self.b.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.raw(v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.raw(v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.raw(v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.b.extend_from_slice(s.as_bytes());
        self.b.push(0);
    }
    fn bytes(&mut self, d: &[u8]) {
        self.u32(d.len() as u32);
        self.b.extend_from_slice(d);
    }
}

// ---- What the `cdr` crate needs: one serde struct tree per message type, every field in
// wire order (it cannot skip a field it does not need, except a trailing run). ----
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Time {
    sec: i32,
    nanosec: u32,
}
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Header {
    stamp: Time,
    frame_id: String,
}
/// `data` as serde_bytes: one bulk read into a Vec.
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Image {
    header: Header,
    height: u32,
    width: u32,
    encoding: String,
    is_bigendian: u8,
    step: u32,
    #[serde(with = "serde_bytes")]
    data: Vec<u8>,
}
/// `data` as a plain `Vec<u8>`, as a serde derive gives by default: a sequence of u8,
/// read element by element.
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct ImagePlainVec {
    header: Header,
    height: u32,
    width: u32,
    encoding: String,
    is_bigendian: u8,
    step: u32,
    data: Vec<u8>,
}
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Transform {
    translation: Vector3,
    rotation: Quaternion,
}
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct TransformStamped {
    header: Header,
    child_frame_id: String,
    transform: Transform,
}
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct TfMessage {
    transforms: Vec<TransformStamped>,
}

fn image_bytes(le: bool, w: u32, h: u32) -> Vec<u8> {
    let data: Vec<u8> = (0..(w * h * 3) as usize).map(|i| (i * 31 % 251) as u8).collect();
    let mut m = W::new(le);
    m.i32(1_700_000_123);
    m.u32(456_789_012);
    m.string("camera_color_optical_frame");
    m.u32(h);
    m.u32(w);
    m.string("rgb8");
    m.u8(0);
    m.u32(w * 3);
    m.bytes(&data);
    m.b
}

fn tf_bytes(le: bool, count: usize) -> Vec<u8> {
    let mut m = W::new(le);
    m.u32(count as u32);
    for k in 0..count {
        m.i32(1_700_000_000 + k as i32);
        m.u32(5 + k as u32);
        m.string(if k == 0 { "odom" } else { "base_link" });
        m.string(&format!("camera_link_{k}"));
        for v in [1.5 + k as f64, -2.25, 0.125] {
            m.f64(v);
        }
        for v in [0.0, 0.0, 0.7071067811865476, 0.7071067811865476] {
            m.f64(v);
        }
    }
    m.b
}

fn stamp(t: &Time) -> u64 {
    (t.sec.max(0) as u64) * 1_000_000_000 + t.nanosec as u64
}

fn check_image(bytes: &[u8]) -> String {
    let Some(SensorMessage::Image(a)) = decode("sensor_msgs/msg/Image", "cdr", bytes).unwrap() else {
        panic!()
    };
    let b: Image = cdr::deserialize(bytes).unwrap();
    let c: ImagePlainVec = cdr::deserialize(bytes).unwrap();
    let ImagePixels::Raw { width, height, encoding, step, big_endian, data } = &a.pixels else {
        panic!()
    };
    let same = a.stamp_ns == stamp(&b.header.stamp)
        && a.frame_id == b.header.frame_id
        && *width == b.width
        && *height == b.height
        && *encoding == b.encoding
        && *step == b.step
        && *big_endian == (b.is_bigendian != 0)
        && *data == b.data
        && c.data == b.data
        && c.header == b.header;
    // The crate's serializer, fed the decoded struct, must give back the same bytes.
    let re: Vec<u8> = if bytes[1] == 1 {
        cdr::serialize::<_, _, cdr::CdrLe>(&b, cdr::Infinite).unwrap()
    } else {
        cdr::serialize::<_, _, cdr::CdrBe>(&b, cdr::Infinite).unwrap()
    };
    format!("same values: {same}; cdr::serialize gives the same bytes: {}", re == bytes)
}

fn check_tf(bytes: &[u8]) -> String {
    let Some(SensorMessage::Transforms(a)) = decode("tf2_msgs/msg/TFMessage", "cdr", bytes).unwrap() else {
        panic!()
    };
    let b: TfMessage = cdr::deserialize(bytes).unwrap();
    let mut same = a.len() == b.transforms.len();
    for (x, y) in a.iter().zip(&b.transforms) {
        let t = &y.transform;
        same &= x.stamp_ns == stamp(&y.header.stamp)
            && x.parent == y.header.frame_id
            && x.child == y.child_frame_id
            && x.translation == [t.translation.x, t.translation.y, t.translation.z]
            && x.rotation == [t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w];
    }
    let re: Vec<u8> = if bytes[1] == 1 {
        cdr::serialize::<_, _, cdr::CdrLe>(&b, cdr::Infinite).unwrap()
    } else {
        cdr::serialize::<_, _, cdr::CdrBe>(&b, cdr::Infinite).unwrap()
    };
    format!("same values: {same}; cdr::serialize gives the same bytes: {}", re == bytes)
}

pub fn run(runs: usize) {
    println!("== 2. ROS 2 CDR: core3d_recording::sensor::decode::decode vs cdr 0.2.4 (serde) ==");
    for le in [true, false] {
        let e = if le { "LE" } else { "BE" };
        println!("  exactness Image 640x480 rgb8 {e}: {}", check_image(&image_bytes(le, 640, 480)));
        println!("  exactness TFMessage x1 {e}: {}", check_tf(&tf_bytes(le, 1)));
        println!("  exactness TFMessage x4 {e}: {}", check_tf(&tf_bytes(le, 4)));
    }
    // Truncated input: both must fail, not panic.
    let img = image_bytes(true, 640, 480);
    let cut = &img[..img.len() - 1];
    let a = decode("sensor_msgs/msg/Image", "cdr", cut).is_err();
    let b = cdr::deserialize::<Image>(cut).is_err();
    println!("  truncated Image (1 byte short): core3d error {a}, cdr error {b}");
    // A length field far beyond the message: how much each allocates before failing.
    let mut bad = tf_bytes(true, 1);
    bad[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    let a = decode("tf2_msgs/msg/TFMessage", "cdr", &bad).is_err();
    let b = cdr::deserialize::<TfMessage>(&bad).is_err();
    println!("  TFMessage claiming 2^32-1 transforms: core3d error {a}, cdr error {b}");
    let mut bad = image_bytes(true, 4, 4);
    let n = bad.len();
    // The data length field sits right before the 48 bytes of data.
    bad[n - 48 - 4..n - 48].copy_from_slice(&(1_000_000_000u32).to_le_bytes());
    let t = std::time::Instant::now();
    let a = decode("sensor_msgs/msg/Image", "cdr", &bad).is_err();
    let ta = t.elapsed();
    let t = std::time::Instant::now();
    let b = cdr::deserialize::<Image>(&bad).is_err();
    let tb = t.elapsed();
    println!("  Image claiming 1 GB of data in a 100-byte message: core3d error {a} in {ta:?}, cdr (serde_bytes) error {b} in {tb:?} (cdr zero-fills a Vec of the claimed length first)");

    for (w, h) in [(640u32, 480u32), (1200, 680)] {
        let bytes = image_bytes(true, w, h);
        let core3d_decode = || {
            black_box(decode("sensor_msgs/msg/Image", "cdr", black_box(&bytes)).unwrap());
        };
        report(
            &format!("Image {w}x{h}x3 ({} B), data as serde_bytes", bytes.len()),
            "cdr",
            pair(
                runs,
                &core3d_decode,
                || {
                    black_box(cdr::deserialize::<Image>(black_box(&bytes)).unwrap());
                },
            ),
        );
        report(
            &format!("Image {w}x{h}x3, data as plain Vec<u8>"),
            "cdr",
            pair(
                runs,
                &core3d_decode,
                || {
                    black_box(cdr::deserialize::<ImagePlainVec>(black_box(&bytes)).unwrap());
                },
            ),
        );
    }
    for count in [1usize, 4] {
        let bytes = tf_bytes(true, count);
        // Small messages: time a batch of 10 000 decodes per run.
        report(
            &format!("10k x TFMessage with {count} transform(s) ({} B)", bytes.len()),
            "cdr",
            pair(
                runs,
                || {
                    for _ in 0..10_000 {
                        black_box(decode("tf2_msgs/msg/TFMessage", "cdr", black_box(&bytes)).unwrap());
                    }
                },
                || {
                    for _ in 0..10_000 {
                        black_box(cdr::deserialize::<TfMessage>(black_box(&bytes)).unwrap());
                    }
                },
            ),
        );
    }
}
