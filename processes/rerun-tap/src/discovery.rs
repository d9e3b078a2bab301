//! Finding the heartbeat services of processes that appear while the tap runs, on a thread of
//! its own.
//!
//! Listing a prefix's services reads every service's configuration from shared memory: 50 to
//! 180 ms on the loaded 2-core machine. Done on the tap's loop, once a second, it held the
//! loop past the 256 messages a 1 kHz stream's subscriber buffers, and the tap missed
//! messages. Here a thread lists them and hands the loop the names it has not seen; the loop
//! only opens a subscriber for each.

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use crossbeam::channel::{Receiver, Sender};
use dexpipe_runtime::admin;
use ipc_types::HEALTH_PREFIX;

/// The process names of heartbeat services found under a prefix, each once.
pub struct HealthDiscovery {
    found: Receiver<String>,
    stop: Arc<AtomicBool>,
}

impl HealthDiscovery {
    /// Starts listing `prefix`'s services every `period`. The thread ends on its next pass
    /// once this is dropped (the tap does not wait for it).
    pub fn start(prefix: &str, period: Duration) -> std::io::Result<Self> {
        let (tx, found) = crossbeam::channel::unbounded();
        let stop = Arc::new(AtomicBool::new(false));
        let prefix = prefix.to_string();
        let stopped = stop.clone();
        std::thread::Builder::new()
            .name("health-discovery".into())
            .spawn(move || discover(&prefix, period, &tx, &stopped))?;
        Ok(Self { found, stop })
    }

    /// The process names found since the last call.
    pub fn new_processes(&self) -> impl Iterator<Item = String> + '_ {
        self.found.try_iter()
    }
}

impl Drop for HealthDiscovery {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn discover(prefix: &str, period: Duration, found: &Sender<String>, stop: &AtomicBool) {
    let mut seen = BTreeSet::new();
    let mut failing = false;
    while !stop.load(Ordering::Relaxed) {
        match admin::list_services(prefix) {
            Ok(services) => {
                failing = false;
                for service in services {
                    if service.pattern != "publish-subscribe" {
                        continue;
                    }
                    let Some(process) = service.name.strip_prefix(HEALTH_PREFIX) else {
                        continue;
                    };
                    if seen.insert(process.to_string()) && found.send(process.to_string()).is_err()
                    {
                        return;
                    }
                }
            }
            Err(err) => {
                if !failing {
                    log::warn!("cannot list the services to find new heartbeats: {err}");
                }
                failing = true;
            }
        }
        std::thread::sleep(period);
    }
}
