//! One device for many simulations: a service thread owns the `Device`; each member (an
//! ensemble's control or variant, run in its own thread) gets a backend whose link sends
//! its requests there and waits for the reply. The service batches: it waits until
//! every live member has a request pending, then runs one pass over all the members
//! waiting at the same kind of pass (one dispatch per kernel over all their particles),
//! answers them and waits again.
//!
//! Which kind it serves: the kind of the longest-waiting request that is neither a
//! density pass (alone, or with the hydro force in one submission) nor a mesh
//! assignment, if there is one, else that of the longest-waiting assignment, else that
//! of the longest-waiting density pass. A member's hydro and tracer passes read the gas
//! its density pass left on the device, the collection of its SPH pass's results
//! (sent with no wait, `Kind::Collect`) reads what that pass found, and its mesh
//! interpolation the sources its assignment left, so a new density pass or assignment
//! (which replaces them) runs only once no live member is waiting at a pass that reads
//! them; a density pass only once every live member is waiting at one; members that
//! took different paths (more mesh refinements, tracer insertions, an earlier end) are
//! served apart and meet again at their next density pass. Every
//! round serves at least one member, so none waits for ever; a member that ends, fails
//! or panics leaves (its link is dropped) and is not waited for. Members in lockstep by
//! step count are served together at every pass.
//!
//! Batching changes no member's results (batch.rs): each is bit-identical to its solo
//! run on the same device.

use super::batch::{Kind, MemberId, Reply, Request};
use super::context::AdapterChoice;
use super::member::{GpuMember, Link};
use super::Device;
use crate::{Error, Result};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

/// A batched ensemble member's backend.
pub type BatchedGpu = GpuMember<Client>;

enum Message {
    Join(MemberId),
    Call(MemberId, Box<Request>, Sender<Result<Reply>>),
    Leave(MemberId),
}

/// How much batching the service did: passes run, and requests they served.
#[derive(Default)]
pub struct Counts {
    pub batches: AtomicU64,
    pub requests: AtomicU64,
}

/// The service: hands out members' backends, all on its one device. Dropping it waits
/// for its members to leave (drop their backends first) and its device to close, so
/// that no device is torn down in the service thread as the process exits.
pub struct Service {
    tx: Sender<Message>,
    adapter: String,
    next: AtomicU64,
    counts: Arc<Counts>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Service {
    fn drop(&mut self) {
        // the service thread ends once every sender is gone: the members' and this one
        let (closed, _) = channel();
        drop(std::mem::replace(&mut self.tx, closed));
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Service {
    /// Open an adapter (as `GpuBackend::new`) and start the service thread on it.
    pub fn open(choice: AdapterChoice) -> std::result::Result<Service, String> {
        let device = Device::open(choice, None)?;
        let adapter = device.adapter_name();
        let (tx, rx) = channel();
        let counts = Arc::new(Counts::default());
        let served = Arc::clone(&counts);
        let thread = std::thread::Builder::new()
            .name("galmix-gpu-service".into())
            .spawn(move || serve(device, rx, &served))
            .map_err(|e| format!("starting the GPU service thread: {e}"))?;
        Ok(Service {
            tx,
            adapter,
            next: AtomicU64::new(0),
            counts,
            thread: Some(thread),
        })
    }

    /// A new member's backend; the member is live (waited for) until it is dropped.
    pub fn member(&self) -> BatchedGpu {
        let id = self.next.fetch_add(1, Ordering::SeqCst);
        // the service outlives every sender, so a send only fails after a service panic,
        // which the member's first call reports
        let _ = self.tx.send(Message::Join(id));
        GpuMember::joined(Client {
            id,
            tx: self.tx.clone(),
            adapter: self.adapter.clone(),
        })
    }

    /// The adapter's description.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// (passes run, requests served) so far.
    pub fn counts(&self) -> (u64, u64) {
        (
            self.counts.batches.load(Ordering::SeqCst),
            self.counts.requests.load(Ordering::SeqCst),
        )
    }
}

/// A member's link to the service.
pub struct Client {
    id: MemberId,
    tx: Sender<Message>,
    adapter: String,
}

fn gone() -> Error {
    Error::Invalid("GPU: the batching service has stopped".into())
}

impl Link for Client {
    fn adapter_name(&self) -> String {
        format!("{} (batched)", self.adapter)
    }

    fn call(&mut self, request: Request) -> Result<Reply> {
        let (tx, rx) = channel();
        self.tx
            .send(Message::Call(self.id, Box::new(request), tx))
            .map_err(|_| gone())?;
        rx.recv().map_err(|_| gone())?
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        let _ = self.tx.send(Message::Leave(self.id));
    }
}

/// A request waiting: its arrival number, the request and where its reply goes.
type Waiting = (u64, Box<Request>, Sender<Result<Reply>>);

/// The service loop: until every sender is gone, take messages and, whenever every live
/// member is waiting, serve a round.
fn serve(mut device: Device, rx: Receiver<Message>, counts: &Counts) {
    let mut live = std::collections::BTreeSet::new();
    let mut pending: BTreeMap<MemberId, Waiting> = BTreeMap::new();
    let mut arrivals = 0u64;
    while let Ok(message) = rx.recv() {
        match message {
            Message::Join(id) => {
                live.insert(id);
            }
            Message::Leave(id) => {
                live.remove(&id);
                pending.remove(&id);
            }
            Message::Call(id, request, reply) => {
                pending.insert(id, (arrivals, request, reply));
                arrivals += 1;
            }
        }
        while !pending.is_empty() && pending.len() >= live.len() {
            serve_round(&mut device, &mut pending, counts);
        }
    }
}

/// The kind to serve (see the module's doc): the oldest request of the passes that read
/// what an earlier pass left (`Kind::replaces`: 0), else of the mesh assignment, else of
/// the density pass.
fn choose(pending: &BTreeMap<MemberId, Waiting>) -> Kind {
    pending
        .values()
        .min_by_key(|w| (w.1.kind().replaces(), w.0))
        .map(|w| w.1.kind())
        .expect("a request is pending")
}

/// One pass over every member waiting at the chosen kind, in member order; each gets
/// its reply (or the pass's error).
fn serve_round(device: &mut Device, pending: &mut BTreeMap<MemberId, Waiting>, counts: &Counts) {
    let kind = choose(pending);
    let ids: Vec<MemberId> = pending
        .iter()
        .filter(|(_, w)| w.1.kind() == kind)
        .map(|(&id, _)| id)
        .collect();
    let taken: Vec<(MemberId, Waiting)> = ids
        .iter()
        .map(|id| (*id, pending.remove(id).expect("listed above")))
        .collect();
    let batch: Vec<(MemberId, &Request)> = taken.iter().map(|(id, w)| (*id, &*w.1)).collect();
    let result = device.serve(&batch);
    counts.batches.fetch_add(1, Ordering::SeqCst);
    counts
        .requests
        .fetch_add(batch.len() as u64, Ordering::SeqCst);
    match result {
        Ok(replies) => {
            for ((_, w), reply) in taken.into_iter().zip(replies) {
                let _ = w.2.send(Ok(reply));
            }
        }
        Err(e) => {
            let text = e.to_string();
            for (_, w) in taken {
                let _ = w.2.send(Err(Error::Invalid(text.clone())));
            }
        }
    }
}
