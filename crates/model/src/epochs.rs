//! Epochs: an epoch closes when every live robot has completed a cycle in it (the usual measure
//! of time under asynchrony). A counter both runtimes and the launcher's live view keep.

/// Counts completed epochs.
#[derive(Clone, Debug)]
pub struct Epochs {
    done: Vec<bool>,
    /// Crashed robots: they take no part in epochs from their crash on.
    gone: Vec<bool>,
    left: usize,
    closed: u64,
    /// A robot has completed a cycle in the epoch under way.
    under_way: bool,
}

impl Epochs {
    pub fn new(n: usize) -> Epochs {
        Epochs {
            done: vec![false; n],
            gone: vec![false; n],
            left: n,
            closed: 0,
            under_way: false,
        }
    }

    /// Robot `r` completed a cycle (its move landed, or was lost).
    pub fn completed(&mut self, r: usize) {
        if self.done.get(r) == Some(&false) && !self.gone[r] {
            self.done[r] = true;
            self.left -= 1;
            self.under_way = true;
            self.close_if_complete();
        }
    }

    /// Robot `r` crashed: the epoch under way, and every later one, closes without it.
    pub fn crashed(&mut self, r: usize) {
        if self.gone.get(r) == Some(&false) {
            if !self.done[r] {
                self.left -= 1;
            }
            self.gone[r] = true;
            self.done[r] = false;
            self.close_if_complete();
        }
    }

    fn close_if_complete(&mut self) {
        if self.left == 0 && self.live() > 0 {
            self.closed += 1;
            self.under_way = false;
            self.done.iter_mut().for_each(|d| *d = false);
            self.left = self.live();
        }
    }

    fn live(&self) -> usize {
        self.gone.iter().filter(|g| !**g).count()
    }

    /// Completed epochs, plus the one in progress if any robot has acted in it.
    pub fn count(&self) -> u64 {
        self.closed + u64::from(self.under_way)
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

    #[test]
    fn a_crashed_robot_takes_no_part_in_epochs() {
        let mut e = Epochs::new(3);
        e.completed(0);
        e.completed(1);
        assert_eq!(e.count(), 1, "the first epoch is under way");
        e.crashed(2);
        assert_eq!(e.count(), 1, "robot 2's crash closed the first epoch");
        e.completed(0);
        e.completed(2);
        assert_eq!(e.count(), 2, "a crashed robot completes nothing");
        e.completed(1);
        e.completed(0);
        assert_eq!(e.count(), 3);
        e.crashed(0);
        e.crashed(1);
        assert_eq!(
            e.count(),
            3,
            "with every robot crashed no epoch is under way"
        );
    }
}
