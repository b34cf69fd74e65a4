//! The junctions' host side (shaders/junctions.wgsl, MODEL §7): each
//! system's slots and statistics on the device, their pipeline constants,
//! and the statistics read back at every observation (formed, broken,
//! lifetimes, and the first sphere that ran out of slots, an error).
//! Without adhesion the buffers are a token size and the kernels leave
//! them alone (ADHESION = false).

use super::{init_buffer, staging_buffer, GpuContext};
use crate::error::{Error, Result};
use crate::model::System;
use crate::stepper::Slot;
use crate::stepper::{JunctionCounts, LIFETIME_BINS};

/// Statistics entries per system: formed, broken, overflow flag, its
/// sphere and step, three spare, then the lifetime bins.
pub(crate) const STATS_LEN: usize = 8 + LIFETIME_BINS;

/// Slots per system: SLOTS per sphere of the contact rows.
pub(crate) fn slots_of(s: &System) -> u64 {
    let p = &s.params;
    let spheres = match p.contact_rows {
        crate::config::ContactRows::Bottom => p.nx as u64,
        crate::config::ContactRows::All => p.n_particles(),
    };
    spheres * p.adhesion.map_or(0, |a| a.slots as u64)
}

/// The junctions of one or more systems on the device.
pub(crate) struct JunctionBuffers {
    pub slots: wgpu::Buffer,
    pub stats: wgpu::Buffer,
    staging: wgpu::Buffer,
    /// (ADHESION, SLOTS) of the kernels.
    pub constants: (bool, u32),
    /// DIRECT of the kernels: a system has the direct effect (MODEL §7).
    direct: bool,
    /// Each system's first slot and first statistics entry.
    pub starts: Vec<(u32, u32)>,
    /// Each system's slot count.
    counts: Vec<u64>,
    /// (nx, slots) for the overflow message.
    nx: u32,
}

impl JunctionBuffers {
    /// Empty slots for `systems`, which must agree on adhesion and its slot
    /// count (the kernels' constants); refuses them otherwise.
    pub fn new(ctx: &GpuContext, systems: &[&System]) -> Result<Self> {
        let first = systems[0].params.adhesion.map(|a| a.slots);
        if systems
            .iter()
            .any(|s| s.params.adhesion.map(|a| a.slots) != first)
        {
            return Err(Error::Gpu(
                "systems of one ensemble must agree on adhesion and adhesion.slots".into(),
            ));
        }
        let mut starts = Vec::with_capacity(systems.len());
        let mut counts = Vec::with_capacity(systems.len());
        let mut total = 0u64;
        for (k, s) in systems.iter().enumerate() {
            starts.push((total as u32, (k * STATS_LEN) as u32));
            counts.push(slots_of(s));
            total += slots_of(s);
        }
        let empty = vec![[-1i32, 0]; total.max(1) as usize];
        let dev = &ctx.device;
        let rw = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let stats_bytes = (STATS_LEN * systems.len() * 4) as u64;
        Ok(JunctionBuffers {
            slots: init_buffer(dev, "junction slots", bytemuck::cast_slice(&empty), rw),
            stats: init_buffer(dev, "junction stats", &vec![0u8; stats_bytes as usize], rw),
            staging: staging_buffer(dev, "junction stats staging", stats_bytes),
            constants: (first.is_some(), first.unwrap_or(1)),
            direct: systems.iter().any(|s| s.params.direct.is_some()),
            starts,
            counts,
            nx: systems[0].params.nx,
        })
    }

    pub fn on(&self) -> bool {
        self.constants.0
    }

    /// The pipeline constants of the contacts (junctions.wgsl, and DIRECT
    /// of common.wgsl: without it the kernels compile no direct effect and
    /// keep the bits they had before it existed; a system with α = 0 in
    /// an ensemble that has it gets s = 1 exactly).
    pub fn pipeline_constants(&self) -> [(&'static str, f64); 3] {
        [
            ("ADHESION", self.constants.0 as u8 as f64),
            ("SLOTS", self.constants.1 as f64),
            ("DIRECT", self.direct as u8 as f64),
        ]
    }

    /// System `k`'s slots as the device holds them (after every submitted
    /// step): for a restart, and for tests.
    pub fn read_slots(&self, ctx: &GpuContext, k: usize) -> Result<Vec<Slot>> {
        let n = self.counts[k];
        if n == 0 {
            return Ok(Vec::new());
        }
        let staging = staging_buffer(&ctx.device, "junction slots staging", n * 8);
        let offset = self.starts[k].0 as u64 * 8;
        ctx.submit("read junction slots", |enc| {
            enc.copy_buffer_to_buffer(&self.slots, offset, &staging, 0, n * 8);
        });
        let bytes = ctx.read_buffer(&staging, n * 8)?;
        let raw: Vec<[i32; 2]> = bytemuck::pod_collect_to_vec(&bytes);
        Ok(raw
            .iter()
            .map(|s| Slot {
                b: s[0],
                formed: s[1] as u32,
            })
            .collect())
    }

    /// Replaces system `k`'s slots (a restart); refuses a slot list of
    /// the wrong length, naming both.
    pub fn write_slots(&self, ctx: &GpuContext, k: usize, slots: &[Slot]) -> Result<()> {
        let n = self.counts[k];
        if slots.len() as u64 != n {
            return Err(Error::Gpu(format!(
                "{} junction slots given for a system of {n} (adhesion.slots × spheres of the contact rows)",
                slots.len()
            )));
        }
        if n == 0 {
            return Ok(());
        }
        let raw: Vec<[i32; 2]> = slots.iter().map(|s| [s.b, s.formed as i32]).collect();
        ctx.queue.write_buffer(
            &self.slots,
            self.starts[k].0 as u64 * 8,
            bytemuck::cast_slice(&raw),
        );
        Ok(())
    }

    /// Encodes the copy of every system's statistics for reading and the
    /// reset of the `observed` systems' (those read next).
    pub fn encode_take(&self, enc: &mut wgpu::CommandEncoder, observed: &[bool]) {
        enc.copy_buffer_to_buffer(&self.stats, 0, &self.staging, 0, self.stats.size());
        let per = (STATS_LEN * 4) as u64;
        for (k, _) in observed.iter().enumerate().filter(|(_, &o)| o) {
            enc.clear_buffer(&self.stats, k as u64 * per, Some(per));
        }
    }

    /// The statistics copied by [`Self::encode_take`] (submitted) of the
    /// `observed` systems (the others' read as zero); the first of them
    /// that ran out of slots is an error.
    pub fn read(&self, ctx: &GpuContext, observed: &[bool]) -> Result<Vec<JunctionCounts>> {
        let bytes = ctx.read_buffer(&self.staging, self.staging.size())?;
        let all: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
        all.chunks(STATS_LEN)
            .zip(observed)
            .map(|(s, &o)| {
                if !o {
                    return Ok(JunctionCounts::default());
                }
                if s[2] != 0 {
                    return Err(Error::JunctionSlots {
                        sphere: s[3] as u64,
                        col: (s[3] % self.nx) as u64,
                        row: (s[3] / self.nx) as u64,
                        step: s[4] as u64,
                        slots: self.constants.1,
                    });
                }
                let mut c = JunctionCounts {
                    formed: s[0] as u64,
                    broken: s[1] as u64,
                    ..Default::default()
                };
                for (b, &n) in c.lifetimes.iter_mut().zip(&s[8..]) {
                    *b = n as u64;
                }
                Ok(c)
            })
            .collect()
    }
}
