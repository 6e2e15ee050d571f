//! `--filter ID[:MASK],...`: which frames capture records and replay sends.
//!
//! Syntax as candump's filters: identifiers and masks are hexadecimal (an optional `0x` prefix is
//! accepted), a frame passes when `frame_id & mask == id & mask` for any entry. An id above
//! 0x7FF, or written with 8 hex digits (`00000123`), is an extended (29-bit) id; standard and
//! extended ids are separate spaces, as on the bus. Without `:MASK` the id must match exactly.
//!
//! The entries become the measurement box's own CAN-selection rules (`mb_firmware::selection`,
//! accept rules, first match wins), so capture on the host selects frames exactly like the box;
//! capture also installs the same entries as kernel filters (`CAN_RAW_FILTER`) so unwanted frames
//! never reach user space.

use mb_firmware::selection::{Action, CanId, CanSelection, IdMatch, Rule, MAX_RULES};

const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_SFF_MASK: u32 = 0x7FF;
const CAN_EFF_MASK: u32 = 0x1FFF_FFFF;

/// One `ID[:MASK]` entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IdFilter {
    pub id: u32,
    pub mask: u32,
    pub extended: bool,
}

impl IdFilter {
    pub fn matches(&self, id: u32, extended: bool) -> bool {
        extended == self.extended && (id & self.mask) == (self.id & self.mask)
    }

    /// The kernel filter (`struct can_filter`): id and mask with the EFF flag, so standard
    /// and extended ids stay apart. RTR frames pass (the RTR bit is not in the mask).
    pub fn kernel_filter(&self) -> (u32, u32) {
        let flag = if self.extended { CAN_EFF_FLAG } else { 0 };
        (self.id | flag, self.mask | CAN_EFF_FLAG)
    }
}

/// Error naming the offending entry.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("filter entry `{entry}`: {reason}")]
pub struct FilterError {
    pub entry: String,
    pub reason: &'static str,
}

fn hex(text: &str) -> Option<u32> {
    let digits = text
        .strip_prefix("0x")
        .or_else(|| text.strip_prefix("0X"))
        .unwrap_or(text);
    if digits.is_empty() || digits.len() > 8 {
        return None;
    }
    u32::from_str_radix(digits, 16).ok()
}

fn digit_count(text: &str) -> usize {
    text.strip_prefix("0x")
        .or_else(|| text.strip_prefix("0X"))
        .unwrap_or(text)
        .len()
}

/// Parse one `ID[:MASK]` entry.
pub fn parse_entry(entry: &str) -> Result<IdFilter, FilterError> {
    let err = |reason| FilterError {
        entry: entry.to_owned(),
        reason,
    };
    let entry_trim = entry.trim();
    let (id_text, mask_text) = match entry_trim.split_once(':') {
        Some((i, m)) => (i.trim(), Some(m.trim())),
        None => (entry_trim, None),
    };
    let id = hex(id_text).ok_or_else(|| err("id is not a hexadecimal number of 1..8 digits"))?;
    if id > CAN_EFF_MASK {
        return Err(err("id does not fit 29 bits"));
    }
    let extended = id > CAN_SFF_MASK || digit_count(id_text) == 8;
    let limit = if extended { CAN_EFF_MASK } else { CAN_SFF_MASK };
    let mask = match mask_text {
        Some(m) => hex(m).ok_or_else(|| err("mask is not a hexadecimal number of 1..8 digits"))?,
        None => limit,
    };
    if mask > limit {
        return Err(err(if extended {
            "mask does not fit 29 bits"
        } else {
            "mask has bits above 0x7FF for a standard id (write the id with 8 digits for an extended one)"
        }));
    }
    Ok(IdFilter { id, mask, extended })
}

/// Parse a comma-separated list (empty entries are errors); the clap value parser of one
/// `--filter` argument.
pub fn parse_list(list: &str) -> Result<Vec<IdFilter>, FilterError> {
    list.split(',').map(parse_entry).collect()
}

/// More filter entries than the measurement box's CAN selection holds.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "--filter: {entries} filter entries; at most {MAX_RULES} (the measurement box's rule limit)"
)]
pub struct SelectionError {
    /// Entries given.
    pub entries: usize,
}

/// The box's CAN selection for these filters: accept each entry, reject everything else; an
/// empty list accepts every frame. At most [`MAX_RULES`] entries, as on the box.
pub fn selection(filters: &[IdFilter]) -> Result<CanSelection, SelectionError> {
    let too_many = SelectionError {
        entries: filters.len(),
    };
    if filters.len() > MAX_RULES {
        return Err(too_many);
    }
    let rules: Vec<Rule> = filters
        .iter()
        .map(|f| Rule {
            ids: IdMatch::Mask {
                value: f.id,
                mask: f.mask,
                extended: f.extended,
            },
            action: Action::Accept(None),
        })
        .collect();
    CanSelection::new(&rules).map_err(|_| too_many)
}

/// Whether the selection keeps the frame (standard/extended id as on the wire).
pub fn keep(selection: &mut CanSelection, id: u32, extended: bool, t_us: u64) -> bool {
    let can_id = if extended {
        CanId::extended(id)
    } else {
        CanId::standard(id)
    };
    selection.keep(can_id, t_us)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_and_masked_entries() {
        let f = parse_list("123,0x200:7F0,18FF0010:1FFFFF00,00000042").unwrap();
        assert_eq!(
            f[0],
            IdFilter {
                id: 0x123,
                mask: 0x7FF,
                extended: false
            }
        );
        assert!(f[0].matches(0x123, false));
        assert!(!f[0].matches(0x123, true), "extended 0x123 is another id");
        assert!(!f[0].matches(0x124, false));
        assert!(f[1].matches(0x20F, false) && !f[1].matches(0x210, false));
        assert!(f[2].extended && f[2].matches(0x18FF_00AB, true));
        assert!(!f[2].matches(0x18FE_00AB, true));
        assert!(f[3].extended && f[3].matches(0x42, true) && !f[3].matches(0x42, false));
    }

    #[test]
    fn bad_entries_are_named() {
        for (text, why) in [
            ("", "hexadecimal"),
            ("12g", "hexadecimal"),
            ("123:", "mask"),
            ("123:FFF", "bits above 0x7FF"),
            ("2FFFFFFF", "29 bits"),
            ("123456789", "hexadecimal"),
        ] {
            let e = parse_entry(text).unwrap_err();
            assert_eq!(e.entry, text);
            assert!(e.to_string().contains(why), "{text}: {e}");
        }
        assert!(parse_list("100,,200").is_err());
    }

    #[test]
    fn kernel_filter_keeps_id_spaces_apart() {
        let std = parse_entry("100:700").unwrap().kernel_filter();
        assert_eq!(std, (0x100, 0x700 | CAN_EFF_FLAG));
        let ext = parse_entry("18FF0000:1FFF0000").unwrap().kernel_filter();
        assert_eq!(
            ext,
            (0x18FF_0000 | CAN_EFF_FLAG, 0x1FFF_0000 | CAN_EFF_FLAG)
        );
        // What the kernel computes: (can_id & mask) == (filter_id & mask).
        let pass = |(id, mask): (u32, u32), can_id: u32| can_id & mask == id & mask;
        assert!(pass(std, 0x1AB));
        assert!(!pass(std, 0x1AB | CAN_EFF_FLAG));
        assert!(pass(ext, 0x18FF_1234 | CAN_EFF_FLAG));
        assert!(!pass(ext, 0x7FF));
    }

    #[test]
    fn selection_agrees_with_entries() {
        let filters = parse_list("100:7F0,300").unwrap();
        let mut sel = selection(&filters).unwrap();
        for id in 0..=0x7FFu32 {
            let expect = filters.iter().any(|f| f.matches(id, false));
            assert_eq!(keep(&mut sel, id, false, 0), expect, "id {id:#x}");
        }
        assert!(!keep(&mut sel, 0x100, true, 0));
        let mut all = selection(&[]).unwrap();
        assert!(keep(&mut all, 0x7FF, false, 0) && keep(&mut all, 0x1234_5678, true, 0));
        let many = vec![filters[0]; MAX_RULES + 1];
        let err = selection(&many).unwrap_err();
        assert_eq!(err.entries, MAX_RULES + 1);
        assert!(err.to_string().starts_with("--filter: "), "{err}");
        assert!(err.to_string().contains("at most"), "{err}");
    }
}
