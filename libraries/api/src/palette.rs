//! The colour each object is drawn in, by every viewer of a map (Foxglove channels, `core3d
//! render`, `map.ply`), so an object looks the same everywhere.

/// A distinct, stable colour per object id (golden-ratio hue steps).
pub fn object_color(id: u32) -> [u8; 3] {
    let hue = (id as f64 * 0.618_033_988_75).fract() * 6.0;
    let (saturation, value) = (0.75, 0.95);
    let c = value * saturation;
    let x = c * (1.0 - ((hue % 2.0) - 1.0).abs());
    let m = value - c;
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    [r, g, b].map(|v| ((v + m) * 255.0).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hue_zero_is_red_at_three_quarters_saturation() {
        // hue 0: (c, 0, 0) + m with c = 0.95 * 0.75 = 0.7125, m = 0.2375.
        assert_eq!(object_color(0), [242, 61, 61]);
        assert_ne!(object_color(1), object_color(2));
    }
}
