//! The firmware images this workspace builds and the chips they must fit.

/// The target every board uses: Cortex-M4F, and the HMI's Cortex-M7 runs the same code.
pub const TARGET: &str = "thumbv7em-none-eabihf";

/// Both images must leave at least this share of flash and of RAM free (issues 3 and 5).
pub const MIN_HEADROOM_PERCENT: f64 = 25.0;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// Name used on the command line (`--board`).
    pub name: &'static str,
    /// Cargo package and binary name.
    pub package: &'static str,
    /// probe-rs chip name (the runner).
    pub chip: &'static str,
    pub flash_bytes: u64,
    pub ram_bytes: u64,
}

pub const BOARDS: &[Board] = &[
    Board {
        name: "vc-ecu",
        package: "vc-ecu-board",
        chip: "STM32G431KBTx",
        flash_bytes: 128 * 1024,
        ram_bytes: 32 * 1024,
    },
    Board {
        name: "mb-firmware",
        package: "mb-firmware-board",
        chip: "STM32G474RETx",
        flash_bytes: 512 * 1024,
        ram_bytes: 128 * 1024,
    },
    Board {
        name: "hmi",
        package: "hmi-board",
        chip: "STM32H7B3LIHxQ",
        flash_bytes: 2048 * 1024,
        // The AXI SRAM its memory.x links into (the LTDC reads the frame buffer from there).
        ram_bytes: 1024 * 1024,
    },
];

/// Boards selected by a `--board` value: one name or `all`.
pub fn select(name: &str) -> Option<Vec<Board>> {
    if name == "all" {
        return Some(BOARDS.to_vec());
    }
    BOARDS
        .iter()
        .find(|board| board.name == name || board.package == name)
        .map(|board| vec![*board])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_by_name_package_or_all() {
        assert_eq!(select("vc-ecu").unwrap()[0].package, "vc-ecu-board");
        assert_eq!(select("mb-firmware-board").unwrap()[0].name, "mb-firmware");
        assert_eq!(select("all").unwrap().len(), BOARDS.len());
        assert!(select("nope").is_none());
    }
}
