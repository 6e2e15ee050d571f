//! CAN selection: which received frames are logged.
//!
//! A [`CanSelection`] is an ordered list of rules. Each rule matches frames by an
//! identifier range or an identifier/mask pair (standard and extended ids are
//! separate spaces) and either accepts or rejects them. The **first matching
//! rule decides**. A frame that matches no rule is accepted when the list has no
//! accept rule (a pure reject list), rejected otherwise.
//!
//! An accept rule may carry a [`Prescaler`]: keep every n-th frame of each id,
//! or at most one frame of each id per time interval. The **first frame of each
//! id is always kept**, so a rarely-sent message is never lost to a prescaler.
//! Prescaler state lives in a bounded per-id table; ids beyond its capacity are
//! logged without prescaling (more data, never less) and counted.

use heapless::index_map::FnvIndexMap;
use heapless::Vec;

/// Maximum number of selection rules (the config parser enforces it).
pub const MAX_RULES: usize = 16;
/// Distinct identifiers tracked by prescalers (power of two for the index map).
pub const MAX_TRACKED_IDS: usize = 128;

/// A CAN identifier with its format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanId {
    pub raw: u32,
    pub extended: bool,
}

impl CanId {
    pub const fn standard(raw: u32) -> Self {
        CanId {
            raw,
            extended: false,
        }
    }
    pub const fn extended(raw: u32) -> Self {
        CanId {
            raw,
            extended: true,
        }
    }
    /// Key for the per-id table: the extended flag in bit 31.
    fn key(self) -> u32 {
        self.raw | if self.extended { 1 << 31 } else { 0 }
    }
}

/// Which identifiers a rule applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdMatch {
    /// `lo <= id <= hi`.
    Range { lo: u32, hi: u32, extended: bool },
    /// `id & mask == value & mask`.
    Mask {
        value: u32,
        mask: u32,
        extended: bool,
    },
}

impl IdMatch {
    pub fn matches(&self, id: CanId) -> bool {
        match *self {
            IdMatch::Range { lo, hi, extended } => {
                extended == id.extended && (lo..=hi).contains(&id.raw)
            }
            IdMatch::Mask {
                value,
                mask,
                extended,
            } => extended == id.extended && (id.raw & mask) == (value & mask),
        }
    }
}

/// Keep a subset of the frames of each id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prescaler {
    /// Keep one frame in `n` (n >= 1) per id.
    Count(u16),
    /// Keep a frame only if at least this long after the last kept one of its id.
    Interval { us: u32 },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Accept(Option<Prescaler>),
    Reject,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rule {
    pub ids: IdMatch,
    pub action: Action,
}

#[derive(Debug, Clone, Copy, Default)]
struct IdState {
    /// Frames seen since the last kept one.
    skipped: u16,
    last_kept_us: u64,
}

/// The configured selection with its prescaler state.
#[derive(Debug, Clone, Default)]
pub struct CanSelection {
    rules: Vec<Rule, MAX_RULES>,
    has_accept: bool,
    state: FnvIndexMap<u32, IdState, MAX_TRACKED_IDS>,
    untracked: u32,
}

/// Rule list longer than [`MAX_RULES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TooManyRules;

impl CanSelection {
    /// Log every frame.
    pub fn all() -> Self {
        Self::default()
    }

    pub fn new(rules: &[Rule]) -> Result<Self, TooManyRules> {
        let mut sel = Self::default();
        for r in rules {
            sel.push(*r)?;
        }
        Ok(sel)
    }

    pub fn push(&mut self, rule: Rule) -> Result<(), TooManyRules> {
        self.rules.push(rule).map_err(|_| TooManyRules)?;
        self.has_accept |= matches!(rule.action, Action::Accept(_));
        Ok(())
    }

    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }

    /// Frames that bypassed a prescaler because the id table was full.
    pub fn untracked(&self) -> u32 {
        self.untracked
    }

    /// Forget the prescaler history (a new recording starts).
    pub fn reset(&mut self) {
        self.state.clear();
        self.untracked = 0;
    }

    /// Decide whether the frame received at `t_us` is logged.
    pub fn keep(&mut self, id: CanId, t_us: u64) -> bool {
        let action = self
            .rules
            .iter()
            .find(|r| r.ids.matches(id))
            .map(|r| r.action)
            .unwrap_or(if self.has_accept {
                Action::Reject
            } else {
                Action::Accept(None)
            });
        let prescaler = match action {
            Action::Reject => return false,
            Action::Accept(None) => return true,
            Action::Accept(Some(p)) => p,
        };
        let key = id.key();
        let Some(st) = self.state.get_mut(&key) else {
            // First frame of this id: always kept.
            let fresh = IdState {
                skipped: 0,
                last_kept_us: t_us,
            };
            if self.state.insert(key, fresh).is_err() {
                self.untracked = self.untracked.saturating_add(1);
            }
            return true;
        };
        match prescaler {
            Prescaler::Count(n) => {
                st.skipped = st.skipped.saturating_add(1);
                if st.skipped >= n.max(1) {
                    st.skipped = 0;
                    st.last_kept_us = t_us;
                    true
                } else {
                    false
                }
            }
            Prescaler::Interval { us } => {
                if t_us.saturating_sub(st.last_kept_us) >= u64::from(us) {
                    st.last_kept_us = t_us;
                    true
                } else {
                    false
                }
            }
        }
    }
}
