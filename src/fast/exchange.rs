//! Threads for one slider: one per band of rows, alive for a whole
//! `advance` (a pool woken per step was measured too slow here, issue 14).
//! After each step a band hands its edge rows to its neighbours through a
//! mailbox per edge and direction, two slots by step parity, stamped with
//! the step: a band waits only for the rows it needs, so no global
//! barrier is needed, and a band can never get more than one step ahead
//! of a neighbour, which is why two slots suffice.

use super::band::{Band, Env, Soa};
use super::simd::{self, Level};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// One row in flight, stamped with the step that made it.
struct Slot {
    stamp: AtomicU64,
    row: Mutex<Soa>,
}

/// The mailbox of one edge in one direction.
struct Mailbox {
    slots: [Slot; 2],
}

impl Mailbox {
    fn new(nx: usize) -> Self {
        let slot = || Slot {
            stamp: AtomicU64::new(0),
            row: Mutex::new(Soa::zeros(1, nx)),
        };
        Mailbox {
            slots: [slot(), slot()],
        }
    }

    fn post(&self, stamp: u64, band: &Band, local: usize) {
        let slot = &self.slots[(stamp % 2) as usize];
        {
            let mut row = slot.row.lock().unwrap_or_else(|e| e.into_inner());
            row.set_row(0, &band.cur, local);
        }
        slot.stamp.store(stamp, Ordering::Release);
    }

    fn take(&self, stamp: u64, band: &mut Band, local: usize) {
        let slot = &self.slots[(stamp % 2) as usize];
        let mut spins = 0u32;
        while slot.stamp.load(Ordering::Acquire) != stamp {
            spins += 1;
            if spins < 2000 {
                std::hint::spin_loop();
            } else {
                // Cores shared with other work: give the neighbour a turn.
                std::thread::yield_now();
            }
        }
        let row = slot.row.lock().unwrap_or_else(|e| e.into_inner());
        band.cur.set_row(local, &row, 0);
    }
}

/// Advances every band by `walls.len()` steps, sampling the first when
/// `sample`; `done` steps were done before (the stamps go on from there).
pub fn advance(
    bands: &mut [Band],
    env: &Env,
    level: Level,
    walls: &[f32],
    sample: bool,
    done: u64,
) {
    let nx = env.c.nx;
    if bands.len() == 1 {
        for (k, &w) in walls.iter().enumerate() {
            simd::step(level, &mut bands[0], env, w, sample && k == 0);
        }
        return;
    }
    // up[e]: band e's top row for band e + 1; down[e]: the other way.
    let up: Vec<Mailbox> = (1..bands.len()).map(|_| Mailbox::new(nx)).collect();
    let down: Vec<Mailbox> = (1..bands.len()).map(|_| Mailbox::new(nx)).collect();
    let last = bands.len() - 1;
    let work = |i: usize, band: &mut Band| {
        for (k, &w) in walls.iter().enumerate() {
            simd::step(level, band, env, w, sample && k == 0);
            let stamp = done + k as u64 + 1;
            if i > 0 {
                down[i - 1].post(stamp, band, band.local(band.a));
            }
            if i < last {
                up[i].post(stamp, band, band.local(band.b - 1));
            }
            if i > 0 {
                up[i - 1].take(stamp, band, 0);
            }
            if i < last {
                let top = band.rows - 1;
                down[i].take(stamp, band, top);
            }
        }
    };
    std::thread::scope(|s| {
        let (first, rest) = bands.split_first_mut().expect("at least one band");
        for (j, band) in rest.iter_mut().enumerate() {
            let work = &work;
            s.spawn(move || work(j + 1, band));
        }
        work(0, first);
    });
}
