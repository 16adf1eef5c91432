//! Repeated reports, limited: one warning per interval instead of one per message.

/// At most one report per `every` seconds of the caller's clock; counts the ones left out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Throttle {
    every: f64,
    last: Option<f64>,
    left_out: u64,
}

impl Throttle {
    /// A throttle letting one report through per `every` seconds.
    pub const fn new(every: f64) -> Self {
        Throttle {
            every,
            last: None,
            left_out: 0,
        }
    }

    /// At time `now` (s): `Some(reports left out since the last one)` when a report may go out
    /// (more than `every` after the last, or the clock ran back, as a reset simulation's does).
    pub fn ready(&mut self, now: f64) -> Option<u64> {
        let due = self.last.is_none_or(|t| now - t > self.every || now < t);
        if due {
            self.last = Some(now);
            Some(std::mem::take(&mut self.left_out))
        } else {
            self.left_out += 1;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_report_per_interval_counting_the_rest() {
        let mut t = Throttle::new(2.0);
        assert_eq!(t.ready(0.0), Some(0));
        assert_eq!(t.ready(1.0), None);
        assert_eq!(t.ready(2.0), None);
        assert_eq!(t.ready(2.1), Some(2));
        // A clock that runs back lets one through.
        assert_eq!(t.ready(0.5), Some(0));
    }
}
