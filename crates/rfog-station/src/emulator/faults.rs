//! Faults an emulator can inject, each once, triggered by the count of command lines received.

use std::str::FromStr;

/// One-shot faults, counted in command lines received over all connections.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Faults {
    /// Close the connection after this many lines.
    pub disconnect_after: Option<u64>,
    /// Stop answering after this many lines, until the client reconnects.
    pub stall_after: Option<u64>,
    /// Push an instrument error into the error queue at this line.
    pub error_at: Option<u64>,
    /// Answer the next frequency (or rate) readback after this many lines 1 % off.
    pub wrong_readback_after: Option<u64>,
}

impl FromStr for Faults {
    type Err = String;

    /// Parses `kind=N[,kind=N...]` with kinds `disconnect-after`, `stall-after`, `error-at`,
    /// `wrong-readback-after`.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut faults = Faults::default();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (kind, n) = item
                .split_once('=')
                .ok_or_else(|| format!("fault `{item}`: expected kind=N"))?;
            let n: u64 = n
                .trim()
                .parse()
                .map_err(|_| format!("fault `{item}`: N must be a whole number"))?;
            let slot = match kind.trim() {
                "disconnect-after" => &mut faults.disconnect_after,
                "stall-after" => &mut faults.stall_after,
                "error-at" => &mut faults.error_at,
                "wrong-readback-after" => &mut faults.wrong_readback_after,
                other => {
                    return Err(format!(
                        "unknown fault `{other}` (disconnect-after, stall-after, error-at, wrong-readback-after)"
                    ))
                }
            };
            *slot = Some(n);
        }
        Ok(faults)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_refuses() {
        let f: Faults = "disconnect-after=5, error-at=2".parse().unwrap();
        assert_eq!(f.disconnect_after, Some(5));
        assert_eq!(f.error_at, Some(2));
        assert!("explode=1"
            .parse::<Faults>()
            .unwrap_err()
            .contains("unknown fault `explode`"));
        assert!("stall-after=x"
            .parse::<Faults>()
            .unwrap_err()
            .contains("whole number"));
    }
}
