//! A direct JSON writer for message payloads: appends to a reused `Vec<u8>`, no intermediate
//! values, no allocation per message. Numbers are formatted exactly as `serde_json` formats them
//! (its float formatter `zmij`, shortest round-trip; `itoa` for integers; non-finite floats as
//! `null`), strings escaped as `serde_json` escapes them.

/// An object being written: `{`, then `"key":value` pairs separated by commas, then `}`.
pub struct Obj<'a> {
    out: &'a mut Vec<u8>,
    first: bool,
}

impl<'a> Obj<'a> {
    pub fn new(out: &'a mut Vec<u8>) -> Self {
        out.push(b'{');
        Self { out, first: true }
    }

    /// Writes the key of the next pair. Keys are this crate's field names (identifiers, checked
    /// in debug builds, which every topic's tests run), so they are copied without an escape scan:
    /// the scan was a tenth of the encoding time.
    #[inline]
    pub fn key(&mut self, key: &str) -> &mut Vec<u8> {
        debug_assert!(is_plain(key), "JSON key {key:?} needs escaping");
        self.out.reserve(key.len() + 4);
        if !self.first {
            self.out.push(b',');
        }
        self.first = false;
        self.out.push(b'"');
        self.out.extend_from_slice(key.as_bytes());
        self.out.extend_from_slice(b"\":");
        self.out
    }

    /// Writes pre-encoded pairs (`"a":1,"b":true`, escaped by their maker).
    #[inline]
    pub fn raw_pairs(&mut self, encoded: &[u8]) {
        self.raw_key(encoded);
    }

    /// Writes a pre-encoded key (from [`key_bytes`]) and returns the buffer for its value.
    #[inline]
    pub fn raw_key(&mut self, encoded: &[u8]) -> &mut Vec<u8> {
        if !self.first {
            self.out.push(b',');
        }
        self.first = false;
        self.out.extend_from_slice(encoded);
        self.out
    }

    pub fn f64(&mut self, key: &str, v: f64) -> &mut Self {
        let out = self.key(key);
        f64_value(out, v);
        self
    }

    /// The pair when `v` is known, nothing otherwise (as serde writes an `Option` field with
    /// `skip_serializing_if = "Option::is_none"`).
    pub fn opt_f64(&mut self, key: &str, v: Option<f64>) -> &mut Self {
        if let Some(v) = v {
            self.f64(key, v);
        }
        self
    }

    pub fn u64(&mut self, key: &str, v: u64) -> &mut Self {
        let out = self.key(key);
        out.extend_from_slice(itoa::Buffer::new().format(v).as_bytes());
        self
    }

    pub fn i64(&mut self, key: &str, v: i64) -> &mut Self {
        let out = self.key(key);
        out.extend_from_slice(itoa::Buffer::new().format(v).as_bytes());
        self
    }

    pub fn bool(&mut self, key: &str, v: bool) -> &mut Self {
        let out = self.key(key);
        out.extend_from_slice(if v { b"true" } else { b"false" });
        self
    }

    pub fn str(&mut self, key: &str, v: &str) -> &mut Self {
        let out = self.key(key);
        string(out, v);
        self
    }

    /// A nested object under `key`, written by `f`.
    pub fn obj(&mut self, key: &str, f: impl FnOnce(&mut Obj<'_>)) -> &mut Self {
        let out = self.key(key);
        let mut inner = Obj::new(out);
        f(&mut inner);
        inner.end();
        self
    }

    pub fn end(self) {
        self.out.push(b'}');
    }
}

/// A float as `serde_json` writes it (`null` when not finite).
#[inline]
pub fn f64_value(out: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        out.extend_from_slice(zmij::Buffer::new().format_finite(v).as_bytes());
    } else {
        out.extend_from_slice(b"null");
    }
}

/// Writes `k / 10^decimals` as a plain decimal (`45.01`, `3.0`), byte for byte what
/// [`f64_value`] writes for the double nearest to it, without its shortest-digits search (the
/// largest cost of a `/can/<Message>` message). That double is exactly `k as f64 / 10^decimals`
/// (both operands exact, division correctly rounded), and a decimal of at most 15 significant
/// digits is the shortest that round-trips. Returns false, writing nothing, outside the range
/// where this holds: k == 0 (the double keeps a sign), |k| >= 10^15, or a value below 10^-4
/// (which the float formatter writes with an exponent from 10^-6).
pub fn scaled_decimal(out: &mut Vec<u8>, k: i64, decimals: u32) -> bool {
    const MAX_DIGITS: u64 = 1_000_000_000_000_000;
    if decimals > 9 {
        return false;
    }
    let pow = 10u64.pow(decimals);
    let mag = k.unsigned_abs();
    if mag == 0 || mag >= MAX_DIGITS || mag * 10_000 < pow {
        return false;
    }
    if k < 0 {
        out.push(b'-');
    }
    out.extend_from_slice(itoa::Buffer::new().format(mag / pow).as_bytes());
    out.push(b'.');
    let mut frac = mag % pow;
    if frac == 0 {
        out.push(b'0');
        return true;
    }
    let mut digits = decimals as usize;
    while frac % 10 == 0 {
        frac /= 10;
        digits -= 1;
    }
    let mut buf = [b'0'; 9];
    for slot in buf[..digits].iter_mut().rev() {
        *slot = b'0' + (frac % 10) as u8;
        frac /= 10;
    }
    out.extend_from_slice(&buf[..digits]);
    true
}

/// True when `s` needs no escaping in a JSON string.
#[inline]
pub fn is_plain(s: &str) -> bool {
    s.bytes().all(|b| b >= 0x20 && b != b'"' && b != b'\\')
}

/// `"key":` escaped, for [`Obj::raw_key`]: keys that come from data (DBC signal names) are
/// encoded once per channel instead of once per message.
pub fn key_bytes(key: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(key.len() + 3);
    string(&mut out, key);
    out.push(b':');
    out
}

/// A JSON string, escaped as `serde_json` escapes it.
pub fn string(out: &mut Vec<u8>, s: &str) {
    out.push(b'"');
    let bytes = s.as_bytes();
    // Fast path (almost every value): nothing to escape.
    if is_plain(s) {
        out.extend_from_slice(bytes);
        out.push(b'"');
        return;
    }
    let mut start = 0;
    for (i, &b) in bytes.iter().enumerate() {
        let esc: &[u8] = match b {
            b'"' => b"\\\"",
            b'\\' => b"\\\\",
            b'\n' => b"\\n",
            b'\r' => b"\\r",
            b'\t' => b"\\t",
            0x08 => b"\\b",
            0x0c => b"\\f",
            0x00..=0x1f => b"",
            _ => continue,
        };
        out.extend_from_slice(&bytes[start..i]);
        if esc.is_empty() {
            const HEX: &[u8; 16] = b"0123456789abcdef";
            out.extend_from_slice(b"\\u00");
            out.push(HEX[usize::from(b >> 4)]);
            out.push(HEX[usize::from(b & 0xf)]);
        } else {
            out.extend_from_slice(esc);
        }
        start = i + 1;
    }
    out.extend_from_slice(&bytes[start..]);
    out.push(b'"');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_escape_like_serde_json() {
        for s in [
            "plain",
            "quote \" and \\ backslash",
            "ctl \u{1} \u{1f} \n \r \t \u{8} \u{c} end",
            "unicode é ✓ \u{7f}",
            "",
        ] {
            let mut out = Vec::new();
            string(&mut out, s);
            assert_eq!(out, serde_json::to_vec(s).unwrap(), "{s:?}");
        }
    }

    #[test]
    fn scaled_decimals_write_what_the_float_formatter_writes() {
        // A small LCG: many (k, decimals) pairs across the whole fast-path range, edges included.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut fast = 0;
        let mut cases: Vec<(i64, u32)> = Vec::new();
        for d in 0..=10u32 {
            for k in [
                1i64,
                -1,
                9,
                10,
                99,
                100,
                101,
                4501,
                -4500,
                999_999_999_999_999,
                1_000_000_000_000_000,
            ] {
                cases.push((k, d));
            }
        }
        for _ in 0..200_000 {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let digits = (x >> 60) as u32; // 0..15 digits of magnitude
            let k = ((x >> 8) % 10u64.pow(digits.max(1))) as i64;
            let k = if x & 1 == 0 { k } else { -k };
            cases.push((k, ((x >> 4) % 10) as u32));
        }
        for (k, d) in cases {
            let mut out = Vec::new();
            if scaled_decimal(&mut out, k, d) {
                fast += 1;
                let value = k as f64 / 10f64.powi(d as i32);
                let mut want = Vec::new();
                f64_value(&mut want, value);
                assert_eq!(
                    String::from_utf8_lossy(&out),
                    String::from_utf8_lossy(&want),
                    "k={k} decimals={d}"
                );
            } else {
                assert!(out.is_empty());
                assert!(
                    k == 0
                        || d > 9
                        || k.unsigned_abs() >= 1_000_000_000_000_000
                        || (k.unsigned_abs() as f64) < 10f64.powi(d as i32) * 1e-4
                );
            }
        }
        assert!(fast > 150_000, "the fast path took only {fast} cases");
    }

    #[test]
    fn numbers_format_like_serde_json() {
        for v in [
            0.0,
            -0.0,
            1.0,
            45.01,
            0.1 + 0.2,
            1e21,
            1e-7,
            -123456.789,
            f64::MAX,
            f64::MIN_POSITIVE,
        ] {
            let mut out = Vec::new();
            f64_value(&mut out, v);
            assert_eq!(out, serde_json::to_vec(&v).unwrap(), "{v}");
        }
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut out = Vec::new();
            f64_value(&mut out, v);
            assert_eq!(out, b"null");
            assert_eq!(serde_json::to_vec(&v).unwrap(), b"null");
        }
        let mut out = Vec::new();
        let mut o = Obj::new(&mut out);
        o.u64("a", u64::MAX)
            .i64("b", i64::MIN)
            .bool("c", true)
            .opt_f64("d", None)
            .opt_f64("e", Some(0.5))
            .obj("t", |t| {
                t.u64("sec", 1_700_000_000).u64("nsec", 123_456_789);
            });
        o.end();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            format!(
                "{{\"a\":{},\"b\":{},\"c\":true,\"e\":0.5,\"t\":{{\"sec\":1700000000,\"nsec\":123456789}}}}",
                u64::MAX,
                i64::MIN
            )
        );
    }
}
