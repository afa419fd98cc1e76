//! A linear scan over the records of an MCAP file that stops cleanly at the first incomplete
//! or malformed record: the basis of reading, verifying and recovering journals.

use mcap::records::{op, Record};

/// One complete record and where it lies in the file.
#[derive(Debug)]
pub struct ScannedRecord<'a> {
    /// Byte offset of the record's opcode.
    pub offset: u64,
    /// Byte offset just past the record.
    pub end: u64,
    /// The parsed record.
    pub record: Record<'a>,
}

/// How a scan ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ScanEnd {
    /// Footer and closing magic found: the file is complete.
    Complete,
    /// The data stops part-way: a crash or a cut-off copy. `offset` is where the last
    /// complete record ends.
    Truncated {
        /// End of the last complete record.
        offset: u64,
        /// What was found there.
        reason: String,
    },
}

/// The result of scanning a file.
#[derive(Debug)]
pub struct Scan<'a> {
    /// Every complete record, in file order.
    pub records: Vec<ScannedRecord<'a>>,
    /// Whether the file ended properly.
    pub end: ScanEnd,
}

/// Scans `bytes`. Fails only if the file does not start with the MCAP magic.
pub fn scan(bytes: &[u8]) -> Result<Scan<'_>, String> {
    let magic = mcap::MAGIC;
    if bytes.len() < magic.len() || &bytes[..magic.len()] != magic {
        return Err("it does not start with the MCAP magic bytes: not an MCAP file".into());
    }
    let mut pos = magic.len();
    let mut records = Vec::new();
    let end = loop {
        if pos == bytes.len() {
            break ScanEnd::Truncated { offset: pos as u64, reason: "the file ends without a footer".into() };
        }
        if bytes.len() - pos < 9 {
            break ScanEnd::Truncated {
                offset: pos as u64,
                reason: format!("{} stray bytes where a record header should be", bytes.len() - pos),
            };
        }
        let opcode = bytes[pos];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&bytes[pos + 1..pos + 9]);
        let len = u64::from_le_bytes(len_bytes);
        let body_start = pos + 9;
        let avail = (bytes.len() - body_start) as u64;
        if len > avail {
            break ScanEnd::Truncated {
                offset: pos as u64,
                reason: format!("a record (opcode {opcode:#04x}) claims {len} bytes but only {avail} remain"),
            };
        }
        let body_end = body_start + len as usize;
        let body = &bytes[body_start..body_end];
        if opcode == 0 || opcode > op::DATA_END {
            break ScanEnd::Truncated { offset: pos as u64, reason: format!("unknown record opcode {opcode:#04x}") };
        }
        let record = match mcap::read::parse_record(opcode, body) {
            Ok(r) => r,
            Err(e) => {
                break ScanEnd::Truncated {
                    offset: pos as u64,
                    reason: format!("a malformed record (opcode {opcode:#04x}): {e}"),
                }
            }
        };
        let is_footer = matches!(record, Record::Footer(_));
        records.push(ScannedRecord { offset: pos as u64, end: body_end as u64, record });
        pos = body_end;
        if is_footer {
            if bytes.len() - pos == magic.len() && &bytes[pos..] == magic {
                break ScanEnd::Complete;
            }
            break ScanEnd::Truncated {
                offset: pos as u64,
                reason: "the footer is not followed by exactly the closing magic bytes".into(),
            };
        }
    };
    Ok(Scan { records, end })
}
