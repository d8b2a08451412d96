//! A pass the host does not wait for: sent with a read-back buffer of its own, whose
//! mapping the device completes at its next wait, whichever pass's that is. The step's
//! SPH pass goes this way (`Backend::begin_density_and_hydro_forces`): the gravity
//! passes after it are recorded and sent with no wait for it, and its results come
//! back in the first of their waits, or when they are taken if none came between.
//! One pass at a time is in flight.

use super::context::ReadBack;
use super::staging::Mapping;
use super::{share_wall, Buffers, Device, Landed, Pass, Sent, Upload, WallShare};
use crate::backend::BackendTimes;
use crate::Result;
use std::sync::mpsc::TryRecvError;
use std::time::Instant;

/// A pass sent, its read-back on its way.
pub(super) struct InFlight {
    reads: ReadBack,
    mapping: Mapping,
    sent: Sent,
    /// Its ranges and timestamps, once landed.
    landed: Option<Landed>,
    /// Its share of the wall time of the wait it landed in.
    times: BackendTimes,
}

impl InFlight {
    pub fn capacity(&self) -> u64 {
        self.reads.array.capacity()
    }

    /// Whether it has landed in the wait just made (its mapping came through), and
    /// then it is read out.
    pub fn try_land(&mut self) -> Result<bool> {
        if self.landed.is_some() {
            return Ok(false);
        }
        match self.mapping.try_recv() {
            Ok(answer) => {
                ReadBack::mapped(Some(answer))?;
                let landed = Landed::read(&mut self.reads, self.sent.stamped, &mut self.times)?;
                self.landed = Some(landed);
                Ok(true)
            }
            Err(TryRecvError::Empty) => Ok(false),
            Err(TryRecvError::Disconnected) => ReadBack::mapped(None).map(|_| false),
        }
    }

    /// Its part in the wait it landed in.
    pub fn share(&mut self) -> WallShare<'_> {
        WallShare {
            timed: &self.sent.timed,
            stamps: self.landed.as_ref().and_then(|l| l.stamps.as_deref()),
            times: &mut self.times,
        }
    }
}

impl Device {
    /// `pass` (as `Device::pass`) sent with no wait: in flight until `land`.
    pub(super) fn send(
        &mut self,
        pass: Pass,
        upload: impl FnOnce(&mut Upload, &mut Buffers) -> Result<()>,
    ) -> Result<()> {
        assert!(self.flight.is_none(), "one pass in flight at a time");
        let mut reads = std::mem::take(&mut self.flight_reads);
        let sent = self.submit(pass, upload, &mut reads)?;
        let mapping = reads.request_map();
        // the recording is the pass's own host time; its wait is shared when it lands
        let mut times = BackendTimes::default();
        if let Some(first) = sent.timed.first() {
            *(first.phase)(&mut times) += sent.clock.elapsed().as_secs_f64();
        }
        self.flight = Some(InFlight {
            reads,
            mapping,
            sent,
            landed: None,
            times,
        });
        Ok(())
    }

    /// The ranges of the pass in flight, waiting for the device where they have not
    /// landed yet; its share of the waits' wall time into this request's times.
    pub(super) fn land(&mut self) -> Result<Vec<Vec<u8>>> {
        let mut f = self.flight.take().expect("a pass in flight");
        // a pass the device has finished lands without a wait
        self.gpu.check()?;
        if !f.try_land()? && f.landed.is_none() {
            let clock = Instant::now();
            self.gpu.wait()?;
            ReadBack::mapped(f.mapping.recv().ok())?;
            let wall = clock.elapsed().as_secs_f64();
            f.landed = Some(Landed::read(&mut f.reads, f.sent.stamped, &mut f.times)?);
            share_wall(&self.gpu, wall, &mut [f.share()]);
        }
        self.times += f.times;
        self.flight_reads = f.reads;
        Ok(f.landed.take().expect("landed").out)
    }
}
