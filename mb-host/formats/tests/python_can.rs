//! python-can as the independent reader: the Vector and PEAK sample logs in python-can's own
//! test data read here as python-can reads them, and python-can reads this crate's ASC, BLF,
//! TRC and candump output back frame-identical.
//!
//! The sample logs come from the python-can sdist on PyPI (fetched by pip into the target
//! folder at test time, never committed). Without python-can (or without the network for the
//! fetch) the tests print SKIPPED, except in CI, where they fail.

use std::path::{Path, PathBuf};
use std::process::Command;

use mb_formats::{Direction, Event, FileReader, Format, HostFrame, Interface, TimedFrame};
use serde::Deserialize;

/// Interpreter: env MB_PYTHON, else <workspace>/.venv/bin/python, else python3.
fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("MB_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

/// Runs tests/can_oracle.py; None (after a SKIPPED line) when python-can is unavailable
/// outside CI.
fn oracle(args: &[&str]) -> Option<Vec<u8>> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/can_oracle.py");
    let out = Command::new(python())
        .arg(&script)
        .args(args)
        .output()
        .expect("python interpreter");
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        if mb_test_support::realworld::in_ci() {
            panic!("python-can oracle unavailable in CI: {why}");
        }
        eprintln!("SKIPPED: python-can oracle unavailable: {why}");
        return None;
    }
    assert!(
        out.status.success(),
        "oracle {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(out.stdout)
}

#[derive(Debug, Deserialize)]
struct PyFrame {
    t: String,
    id: u32,
    ext: bool,
    rtr: bool,
    err: bool,
    fd: bool,
    brs: bool,
    esi: bool,
    dlc: u32,
    data: String,
    rx: bool,
}

impl PyFrame {
    fn time_ns(&self) -> i128 {
        // The float's decimal text, exactly (python prints the shortest round-tripping form).
        let (int, frac) = self.t.split_once('.').unwrap_or((&self.t, ""));
        let frac: String = frac.chars().chain(std::iter::repeat('0')).take(9).collect();
        int.parse::<i128>().unwrap() * 1_000_000_000 + frac.parse::<i128>().unwrap()
    }
}

fn python_can_reads(format: &str, path: &Path) -> Option<Vec<PyFrame>> {
    let json = oracle(&["read", format, path.to_str().unwrap()])?;
    Some(serde_json::from_slice(&json).expect("oracle JSON"))
}

fn read_ours(path: &Path) -> (Format, Vec<TimedFrame>, Vec<String>) {
    let bytes = std::fs::read(path).unwrap();
    let format = Format::detect(&bytes[..bytes.len().min(4096)])
        .unwrap_or_else(|| panic!("{}: not detected", path.display()));
    let mut frames = Vec::new();
    let mut issues = Vec::new();
    for event in FileReader::new(format, bytes.as_slice()) {
        match event {
            Event::Frame(f) => frames.push(f),
            Event::Issue(i) => issues.push(i.to_string()),
        }
    }
    (format, frames, issues)
}

/// What python-can's message says and ours must equal; `tolerance_ns` is the format's time
/// resolution (and python's float rounding).
fn assert_same(what: &str, ours: &[TimedFrame], py: &[PyFrame], tolerance_ns: i128) {
    assert_eq!(ours.len(), py.len(), "{what}: frame count");
    for (i, (o, p)) in ours.iter().zip(py).enumerate() {
        let f = &o.frame;
        let at = format!("{what}: frame {i} ({p:?} vs {f:?} at {})", o.time_ns);
        assert!(
            (i128::from(o.time_ns) - p.time_ns()).abs() <= tolerance_ns,
            "{at}: time"
        );
        assert_eq!(f.error, p.err, "{at}: error flag");
        if f.error {
            // python-can keeps only the flag (candump, ASC); where it keeps more, compare it.
            if p.id != 0 || !p.data.is_empty() {
                assert_eq!(f.id, p.id, "{at}: error id");
                assert_eq!(hex(f.payload()), p.data, "{at}: error data");
            }
            continue;
        }
        assert_eq!((f.id, f.extended), (p.id, p.ext), "{at}: id");
        assert_eq!(
            (f.rtr, f.fd, f.brs, f.esi),
            (p.rtr, p.fd, p.brs, p.esi),
            "{at}: flags"
        );
        if f.rtr {
            assert_eq!(u32::from(f.len), p.dlc, "{at}: remote length");
        } else {
            assert_eq!(hex(f.payload()), p.data, "{at}: data");
        }
        if let Some(d) = f.direction {
            assert_eq!(d == Direction::Rx, p.rx, "{at}: direction");
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn sample_data() -> Option<PathBuf> {
    let dest = Path::new(env!("CARGO_TARGET_TMPDIR")).join("python-can-testdata");
    std::fs::create_dir_all(&dest).unwrap();
    let out = oracle(&["fetch", dest.to_str().unwrap()])?;
    Some(PathBuf::from(String::from_utf8(out).unwrap().trim()))
}

#[test]
fn vector_and_peak_samples_read_as_python_can_reads_them() {
    let Some(data) = sample_data() else { return };
    let mut files: Vec<PathBuf> = std::fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("asc" | "blf" | "trc")
            )
        })
        .collect();
    files.sort();
    assert!(
        files.len() >= 20,
        "python-can's test data: {} logs",
        files.len()
    );
    let mut frames = 0;
    for path in &files {
        let ext = path.extension().unwrap().to_str().unwrap();
        let (format, ours, issues) = read_ours(path);
        let expected = match ext {
            "asc" => Format::Asc,
            "blf" => Format::Blf,
            _ => Format::Trc,
        };
        let name = path.file_name().unwrap().to_string_lossy();
        assert_eq!(format, expected, "{name}: detected by content");
        assert!(issues.is_empty(), "{name}: {issues:?}");
        let py = python_can_reads(ext, path).unwrap();
        // python-can reads times as floats of seconds since 1970: about 0.3 µs of rounding.
        assert_same(&name, &ours, &py, 1_000);
        frames += ours.len();
    }
    assert!(frames > 100, "{frames} frames in the samples");
}

/// Frames of every kind the formats carry: 11/29-bit ids, remote (with a length), error, CAN
/// FD with and without BRS/ESI up to 64 bytes, both directions, two channels.
fn sample_frames() -> Vec<(u64, HostFrame)> {
    let t0 = 1_734_906_767_333_604_000u64;
    let mut frames = Vec::new();
    let mut push = |dt_us: u64, frame: HostFrame| frames.push((t0 + dt_us * 1000, frame));
    let can = |name| Interface::new(name).unwrap();
    push(
        0,
        HostFrame {
            direction: Some(Direction::Rx),
            interface: can("can0"),
            ..HostFrame::classic(0x123, false, &[1, 2, 3])
        },
    );
    push(
        17,
        HostFrame {
            direction: Some(Direction::Tx),
            interface: can("can1"),
            ..HostFrame::classic(0x18FF_0001, true, &[0xAA; 8])
        },
    );
    push(
        250,
        HostFrame {
            direction: Some(Direction::Rx),
            interface: can("can0"),
            ..HostFrame::classic(0x7FF, false, &[])
        },
    );
    push(
        999_999,
        HostFrame {
            rtr: true,
            len: 4,
            direction: Some(Direction::Tx),
            interface: can("can0"),
            ..HostFrame::classic(0x100, false, &[])
        },
    );
    push(
        1_000_001,
        HostFrame {
            error: true,
            interface: can("can0"),
            direction: Some(Direction::Rx),
            ..HostFrame::classic(0x80, false, &[0, 0, 0, 0, 0, 0, 0, 0])
        },
    );
    let mut fd = HostFrame {
        fd: true,
        brs: true,
        direction: Some(Direction::Rx),
        interface: can("can1"),
        ..HostFrame::classic(0x1ABC_DEF0, true, &[])
    };
    fd.len = 64;
    for (i, b) in fd.data.iter_mut().enumerate() {
        *b = i as u8;
    }
    push(2_500_000, fd.clone());
    let mut fd12 = HostFrame {
        brs: false,
        esi: true,
        extended: false,
        id: 0x321,
        len: 12,
        ..fd
    };
    fd12.direction = Some(Direction::Tx);
    push(3_000_123, fd12);
    for i in 0..200u64 {
        push(
            4_000_000 + i * 997,
            HostFrame {
                direction: Some(Direction::Rx),
                interface: can("can0"),
                ..HostFrame::classic(0x200 + (i as u32 % 50), false, &i.to_le_bytes())
            },
        );
    }
    frames
}

fn write_file(format: Format, path: &Path, frames: &[(u64, HostFrame)]) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = format.writer(std::io::BufWriter::new(file));
    for (t, f) in frames {
        w.write_frame(*t, f).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn python_can_reads_the_exports_back_frame_identical() {
    let dir = tempfile::tempdir().unwrap();
    let frames = sample_frames();
    for (format, ext) in [
        (Format::Asc, "asc"),
        (Format::Blf, "blf"),
        (Format::Trc, "trc"),
        (Format::Candump, "candump"),
    ] {
        let path = dir.path().join(format!("out.{ext}"));
        write_file(format, &path, &frames);
        let Some(py) = python_can_reads(ext, &path) else {
            return;
        };
        // python-can's TRC reader skips error frames (ER lines); every other reader keeps them.
        // candump logs (as `candump -L` writes them) have no direction.
        let expected: Vec<TimedFrame> = frames
            .iter()
            .filter(|(_, f)| !(format == Format::Trc && f.error))
            .map(|(t, f)| {
                let mut frame = f.clone();
                if format == Format::Candump {
                    frame.direction = None;
                }
                TimedFrame {
                    offset: 0,
                    time_ns: *t,
                    frame,
                }
            })
            .collect();
        // Every format here has microseconds (BLF: ns); python's floats add < 1 µs.
        assert_same(ext, &expected, &py, 1_000);
    }
}
