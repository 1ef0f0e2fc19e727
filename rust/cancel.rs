//! Cooperative cancellation of batch work (docs/model.md §7, *Interruptible batches*).
//!
//! The core knows nothing of signals: a batch loop checks a [`Cancel`] token before each item
//! and stops with [`CoreError::Interrupted`] once it is set. The Python binding sets the token
//! when the interpreter reports a signal (Ctrl-C), polling from the calling thread while the
//! work runs on another.
use crate::error::CoreError;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A cancellation token shared by a batch and whoever may stop it; clones share the flag (so a
/// fit's settings can carry the batch's token into its iteration, docs/model.md §7).
#[derive(Debug, Default, Clone)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    pub fn new() -> Self {
        Cancel(Arc::new(AtomicBool::new(false)))
    }

    /// Asks the batch to stop at its next item.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(CoreError::Interrupted)` once cancelled.
    pub fn check(&self) -> Result<(), CoreError> {
        if self.is_cancelled() {
            Err(CoreError::Interrupted)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cancelled_token_stops_a_batch() {
        let c = Cancel::new();
        assert!(c.check().is_ok());
        c.cancel();
        assert_eq!(c.check(), Err(CoreError::Interrupted));
    }
}
