//! Epochs: an epoch closes when every live robot has completed a cycle in it (the usual measure
//! of time under asynchrony). A counter both runtimes and the launcher's live view keep.

/// Counts completed epochs.
#[derive(Clone, Debug)]
pub struct Epochs {
    done: Vec<bool>,
    left: usize,
    closed: u64,
}

impl Epochs {
    pub fn new(n: usize) -> Epochs {
        Epochs {
            done: vec![false; n],
            left: n,
            closed: 0,
        }
    }

    /// Robot `r` completed a cycle (its move landed, or was lost).
    pub fn completed(&mut self, r: usize) {
        if self.done.get(r) == Some(&false) {
            self.done[r] = true;
            self.left -= 1;
            if self.left == 0 {
                self.closed += 1;
                self.done.iter_mut().for_each(|d| *d = false);
                self.left = self.done.len();
            }
        }
    }

    /// Completed epochs, plus the one in progress if any robot has acted in it.
    pub fn count(&self) -> u64 {
        self.closed + u64::from(self.left < self.done.len())
    }
}

#[cfg(test)]
mod tests {
    use super::Epochs;

    #[test]
    fn an_epoch_closes_when_every_robot_cycled() {
        let mut e = Epochs::new(3);
        assert_eq!(e.count(), 0);
        e.completed(0);
        e.completed(0);
        assert_eq!(e.count(), 1);
        e.completed(1);
        e.completed(2);
        assert_eq!(e.count(), 1);
        e.completed(2);
        assert_eq!(e.count(), 2);
        e.completed(99);
        assert_eq!(e.count(), 2);
    }
}
