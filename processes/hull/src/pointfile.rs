//! Point files in and hull meshes out: ASCII `.xyz` (one `x y z` line per point) and PLY
//! (binary little/big endian or ASCII; the `vertex` element's `x y z`), OBJ and binary STL.

use crate::error::HullError;
use crate::quickhull::Hull;
use glam::DVec3;
use std::io::Write;
use std::path::Path;

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> HullError + '_ {
    move |source| HullError::FileIo { path: path.display().to_string(), source }
}

fn file_err(path: &Path, message: impl Into<String>) -> HullError {
    HullError::File {
        path: path.display().to_string(),
        message: message.into(),
    }
}

/// Reads a point file, choosing the format by extension (`.xyz`, `.ply`; case-insensitive).
pub fn try_read_points(path: &Path) -> Result<Vec<DVec3>, HullError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("xyz") | Some("txt") => parse_xyz(&bytes).map_err(|m| file_err(path, m)),
        Some("ply") => parse_ply(&bytes).map_err(|m| file_err(path, m)),
        _ => Err(file_err(
            path,
            "unknown point file type (expected .xyz or .ply)",
        )),
    }
}

/// Parses ASCII XYZ: one point per line as three numbers (further columns ignored); blank
/// lines and lines starting with `#` are skipped.
pub fn parse_xyz(bytes: &[u8]) -> Result<Vec<DVec3>, String> {
    let text = std::str::from_utf8(bytes).map_err(|e| format!("not UTF-8: {e}"))?;
    let mut pts = Vec::new();
    for (no, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty());
        let mut c = [0.0; 3];
        for v in &mut c {
            let tok = it
                .next()
                .ok_or_else(|| format!("line {}: expected three numbers", no + 1))?;
            *v = tok
                .parse()
                .map_err(|e| format!("line {}: {tok:?}: {e}", no + 1))?;
        }
        pts.push(DVec3::from_array(c));
    }
    Ok(pts)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Result<Self, String> {
        Ok(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return Err(format!("unknown PLY type {s:?}")),
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar(String, Scalar),
    List(Scalar, Scalar),
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    Little,
    Big,
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    format: Format,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len());
        let end = end.ok_or("PLY body is truncated")?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn read(&mut self, t: Scalar) -> Result<f64, String> {
        let big = self.format == Format::Big;
        let b = self.take(t.size())?;
        macro_rules! num {
            ($ty:ty) => {{
                let mut a = [0u8; std::mem::size_of::<$ty>()];
                a.copy_from_slice(b);
                if big {
                    <$ty>::from_be_bytes(a) as f64
                } else {
                    <$ty>::from_le_bytes(a) as f64
                }
            }};
        }
        Ok(match t {
            Scalar::I8 => num!(i8),
            Scalar::U8 => num!(u8),
            Scalar::I16 => num!(i16),
            Scalar::U16 => num!(u16),
            Scalar::I32 => num!(i32),
            Scalar::U32 => num!(u32),
            Scalar::F32 => num!(f32),
            Scalar::F64 => num!(f64),
        })
    }
}

/// Parses a PLY file (binary little endian, binary big endian or ASCII) and returns the
/// `x y z` of its `vertex` element.
pub fn parse_ply(bytes: &[u8]) -> Result<Vec<DVec3>, String> {
    let marker = b"end_header";
    let hdr_end = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or("PLY header has no end_header")?;
    let mut body = hdr_end + marker.len();
    if bytes.get(body) == Some(&b'\r') {
        body += 1;
    }
    if bytes.get(body) == Some(&b'\n') {
        body += 1;
    }
    let header = std::str::from_utf8(&bytes[..hdr_end]).map_err(|_| "PLY header is not text")?;
    let mut lines = header.lines().map(str::trim);
    if lines.next() != Some("ply") {
        return Err("not a PLY file".into());
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, _] => {
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::Little,
                    "binary_big_endian" => Format::Big,
                    _ => return Err(format!("unknown PLY format {f:?}")),
                })
            }
            ["element", name, count] => elements.push(Element {
                name: (*name).to_string(),
                count: count.parse().map_err(|_| format!("bad count {count:?}"))?,
                props: Vec::new(),
            }),
            ["property", "list", c, t, _] => elements
                .last_mut()
                .ok_or("property before element")?
                .props
                .push(Property::List(Scalar::parse(c)?, Scalar::parse(t)?)),
            ["property", t, name] => elements
                .last_mut()
                .ok_or("property before element")?
                .props
                .push(Property::Scalar((*name).to_string(), Scalar::parse(t)?)),
            [] | ["comment", ..] | ["obj_info", ..] => {}
            _ => return Err(format!("unexpected PLY header line {line:?}")),
        }
    }
    let format = format.ok_or("PLY header has no format line")?;
    let vertex = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or("PLY file has no vertex element")?;
    let axis = |n: &str| {
        elements[vertex]
            .props
            .iter()
            .position(|p| matches!(p, Property::Scalar(name, _) if name == n))
            .ok_or(format!("PLY vertex element has no {n}"))
    };
    let (ix, iy, iz) = (axis("x")?, axis("y")?, axis("z")?);
    if format == Format::Ascii {
        let text = std::str::from_utf8(&bytes[body..]).map_err(|_| "PLY body is not text")?;
        let mut tokens = text.split_whitespace();
        let mut pts = Vec::new();
        for (ei, e) in elements.iter().enumerate() {
            for _ in 0..e.count {
                let mut vals = Vec::with_capacity(e.props.len());
                for p in &e.props {
                    let mut next = || -> Result<f64, String> {
                        let t = tokens.next().ok_or("PLY body is truncated")?;
                        t.parse().map_err(|_| format!("bad number {t:?}"))
                    };
                    match p {
                        Property::Scalar(..) => vals.push(next()?),
                        Property::List(..) => {
                            let n = next()? as usize;
                            for _ in 0..n {
                                next()?;
                            }
                            vals.push(0.0);
                        }
                    }
                }
                if ei == vertex {
                    pts.push(DVec3::new(vals[ix], vals[iy], vals[iz]));
                }
            }
            if ei == vertex {
                return Ok(pts);
            }
        }
        return Ok(pts);
    }
    let mut r = Reader {
        data: bytes,
        pos: body,
        format,
    };
    let mut pts = Vec::new();
    for (ei, e) in elements.iter().enumerate() {
        if ei == vertex {
            pts.reserve(e.count.min(bytes.len()));
        }
        for _ in 0..e.count {
            let mut xyz = [0.0; 3];
            for (pi, p) in e.props.iter().enumerate() {
                match p {
                    Property::Scalar(_, t) => {
                        let v = r.read(*t)?;
                        if ei == vertex {
                            if pi == ix {
                                xyz[0] = v;
                            } else if pi == iy {
                                xyz[1] = v;
                            } else if pi == iz {
                                xyz[2] = v;
                            }
                        }
                    }
                    Property::List(c, t) => {
                        let n = r.read(*c)? as usize;
                        r.take(n.checked_mul(t.size()).ok_or("PLY list too long")?)?;
                    }
                }
            }
            if ei == vertex {
                pts.push(DVec3::from_array(xyz));
            }
        }
        if ei == vertex {
            break;
        }
    }
    Ok(pts)
}

/// Writes points as binary little-endian PLY with double coordinates.
pub fn try_write_ply(path: &Path, points: &[DVec3]) -> Result<(), HullError> {
    let mut out = Vec::with_capacity(points.len() * 24 + 128);
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nend_header\n",
        points.len()
    )?;
    for p in points {
        for c in p.to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    std::fs::write(path, out).map_err(io_err(path))
}

/// Writes points as ASCII XYZ with round-trip precision.
pub fn try_write_xyz(path: &Path, points: &[DVec3]) -> Result<(), HullError> {
    let mut out = Vec::with_capacity(points.len() * 60);
    for p in points {
        writeln!(out, "{:?} {:?} {:?}", p.x, p.y, p.z)?;
    }
    std::fs::write(path, out).map_err(io_err(path))
}

/// Writes the hull as a mesh, choosing OBJ or binary STL by extension.
pub fn try_write_mesh(path: &Path, hull: &Hull) -> Result<(), HullError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let mut out = Vec::new();
    match ext.as_deref() {
        Some("obj") => {
            writeln!(
                out,
                "# tandem hull: {} vertices, {} faces",
                hull.vertices.len(),
                hull.faces.len()
            )?;
            for v in &hull.vertices {
                writeln!(out, "v {:?} {:?} {:?}", v.x, v.y, v.z)?;
            }
            for f in &hull.faces {
                writeln!(out, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1)?;
            }
        }
        Some("stl") => {
            let mut header = [0u8; 80];
            let tag = b"tandem hull";
            header[..tag.len()].copy_from_slice(tag);
            out.extend_from_slice(&header);
            let n = u32::try_from(hull.faces.len())
                .map_err(|_| file_err(path, "too many faces for STL"))?;
            out.extend_from_slice(&n.to_le_bytes());
            for (f, pl) in hull.faces.iter().zip(&hull.planes) {
                for c in pl.normal.to_array() {
                    out.extend_from_slice(&(c as f32).to_le_bytes());
                }
                for &v in f {
                    for c in hull.vertices[v as usize].to_array() {
                        out.extend_from_slice(&(c as f32).to_le_bytes());
                    }
                }
                out.extend_from_slice(&0u16.to_le_bytes());
            }
        }
        _ => return Err(file_err(path, "unknown mesh type (expected .obj or .stl)")),
    }
    std::fs::write(path, out).map_err(io_err(path))
}
