//! The staging of a pass's transfers: its uploads gathered on the host and copied into
//! one host-visible buffer of the backend's own (so the device counters see every byte
//! and every buffer), and its results copied back into a read-back buffer and mapped
//! once the pass's one submission is done.

use super::context::{DeviceArray, Gpu};
use crate::{Error, Result};

/// One copy of a pass's uploads: (destination, its first byte, source (None: the
/// staging buffer), its first byte, length).
type Copy = (wgpu::Buffer, u64, Option<wgpu::Buffer>, u64, u64);

/// One host-visible upload buffer and the state of its mapping for writing.
struct Slot {
    array: DeviceArray,
    /// The answer to the last request to map `array`, while it is not known.
    mapping: Option<Mapping>,
    mapped: bool,
}

/// Where a pass's uploads are staged: its writes are gathered on the host, then copied
/// into a host-visible buffer (grown like the others, mapped for writing again as soon
/// as a submission has been made) and from there into their buffers by copies recorded
/// ahead of the pass's kernels. Passes take two such buffers in turn, so a pass sent
/// without waiting for it (`Device::send`) leaves the next pass a buffer already mapped,
/// freed by the wait before.
pub struct UploadStaging {
    slots: [Slot; 2],
    /// The slot the next pass stages into.
    next: usize,
    bytes: Vec<u8>,
    /// (destination, its first byte, source (None: the staging buffer, from `bytes`),
    /// its first byte, length).
    copies: Vec<Copy>,
}

impl Default for UploadStaging {
    fn default() -> Self {
        Self::new()
    }
}

impl UploadStaging {
    pub fn new() -> UploadStaging {
        let slot = || Slot {
            array: DeviceArray::new(
                "upload staging",
                wgpu::BufferUsages::MAP_WRITE | wgpu::BufferUsages::COPY_SRC,
            ),
            mapping: None,
            mapped: false,
        };
        UploadStaging {
            slots: [slot(), slot()],
            next: 0,
            bytes: Vec::new(),
            copies: Vec::new(),
        }
    }

    pub fn capacity(&self) -> u64 {
        self.slots.iter().map(|s| s.array.capacity()).sum()
    }

    /// Drop what a pass that failed left staged.
    pub fn clear(&mut self) {
        self.bytes.clear();
        self.copies.clear();
    }

    /// Copy the staged writes into this pass's staging buffer and record their copies
    /// into `encoder`.
    pub fn record(&mut self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder) -> Result<()> {
        if self.bytes.is_empty() {
            for (dst, at, src, from, len) in self.copies.drain(..) {
                let src = src.expect("only copies on the device without staged bytes");
                encoder.copy_buffer_to_buffer(&src, from, &dst, at, len);
            }
            return Ok(());
        }
        let total = self.bytes.len() as u64;
        // both grow together, so that neither grows later when its turn comes
        for slot in &mut self.slots {
            slot.ensure(gpu, total)?;
        }
        let slot = &mut self.slots[self.next];
        self.next = 1 - self.next;
        slot.map(gpu)?;
        let buffer = slot.array.buffer();
        {
            let mut view = buffer
                .get_mapped_range_mut(0..total)
                .map_err(|e| Error::Invalid(format!("GPU upload: {e}")))?;
            view.copy_from_slice(&self.bytes);
        }
        buffer.unmap();
        slot.mapped = false;
        for (dst, at, src, from, len) in self.copies.drain(..) {
            encoder.copy_buffer_to_buffer(src.as_ref().unwrap_or(buffer), from, &dst, at, len);
        }
        self.bytes.clear();
        Ok(())
    }

    /// Ask for the staging buffers to be mapped again once the submissions of their
    /// copies are done (the device's next wait then completes the mapping).
    pub fn request_map(&mut self) {
        for slot in &mut self.slots {
            slot.request_map();
        }
    }
}

impl Slot {
    /// Room for `bytes`; a new buffer is not mapped yet.
    fn ensure(&mut self, gpu: &Gpu, bytes: u64) -> Result<()> {
        let generation = self.array.generation();
        self.array.ensure(gpu, bytes)?;
        if self.array.generation() != generation {
            self.mapping = None;
            self.mapped = false;
        }
        Ok(())
    }

    /// Have the buffer mapped for writing, waiting for the device where the mapping
    /// asked after its last submission has not come through yet.
    fn map(&mut self, gpu: &Gpu) -> Result<()> {
        if self.mapped {
            return Ok(());
        }
        if self.mapping.is_none() {
            self.request_map();
        }
        let rx = self.mapping.take().expect("a mapping was asked");
        // a new buffer, or one whose copies are done, maps without a wait
        let answer = match rx.try_recv() {
            Ok(a) => a,
            Err(_) => match gpu.check().map(|_| rx.try_recv()) {
                Ok(Ok(a)) => a,
                _ => {
                    gpu.wait()?;
                    rx.recv()
                        .map_err(|_| Error::Invalid("GPU upload staging was dropped".into()))?
                }
            },
        };
        answer.map_err(|e| Error::Invalid(format!("GPU upload staging: {e}")))?;
        self.mapped = true;
        Ok(())
    }

    fn request_map(&mut self) {
        if self.mapped || self.mapping.is_some() || self.array.capacity() == 0 {
            return;
        }
        let (tx, rx) = std::sync::mpsc::channel();
        self.array
            .buffer()
            .map_async(wgpu::MapMode::Write, .., move |r| {
                let _ = tx.send(r);
            });
        self.mapping = Some(rx);
    }
}

/// A pass's uploads, staged until the pass is recorded (`UploadStaging::record`).
pub struct Upload<'a> {
    pub gpu: &'a Gpu,
    pub staging: &'a mut UploadStaging,
}

impl Upload<'_> {
    /// Stage `bytes` for byte `offset` of `array`, counted as the array's kind of
    /// transfer.
    pub(super) fn stage(&mut self, array: &DeviceArray, offset: u64, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        // copies move whole words; every row type here is made of 4-byte words
        assert!(
            bytes.len().is_multiple_of(4) && offset.is_multiple_of(4),
            "4-byte words"
        );
        let len = bytes.len() as u64;
        self.gpu.count(|c| {
            if array.mesh {
                c.mesh_bytes_up += len;
            } else {
                c.bytes_up += len;
            }
        });
        let s = &mut *self.staging;
        s.copies.push((
            array.buffer().clone(),
            offset,
            None,
            s.bytes.len() as u64,
            len,
        ));
        s.bytes.extend_from_slice(bytes);
    }

    /// Copy `len` bytes from byte `from` of `src` to byte `at` of `dst` on the device,
    /// in order with the uploads (nothing crosses to the host: not counted as a transfer).
    pub fn copy(&mut self, src: &DeviceArray, from: u64, dst: &DeviceArray, at: u64, len: u64) {
        if len == 0 {
            return;
        }
        assert!(
            from + len <= src.capacity && at + len <= dst.capacity,
            "copies within the arrays"
        );
        let copy = (
            dst.buffer().clone(),
            at,
            Some(src.buffer().clone()),
            from,
            len,
        );
        self.staging.copies.push(copy);
    }
}

/// wgpu's answer to a request to map a buffer.
pub type MapAnswer = std::result::Result<(), wgpu::BufferAsyncError>;

/// Where the answer to a request to map a read-back buffer comes.
pub type Mapping = std::sync::mpsc::Receiver<MapAnswer>;

/// Where read-backs land: a host-visible buffer the ranges read are copied into, in
/// the pass's own submission, and mapped once it is done.
pub struct ReadBack {
    pub array: DeviceArray,
    /// Bytes of each range read, and each rounded to whole words.
    sizes: Vec<(u64, u64)>,
}

impl Default for ReadBack {
    fn default() -> Self {
        Self::new()
    }
}

impl ReadBack {
    pub fn new() -> ReadBack {
        ReadBack {
            array: DeviceArray::staging("read-back staging"),
            sizes: Vec::new(),
        }
    }

    /// Record the copies of each source range (array, first byte, bytes) into the
    /// staging buffer, counted as each array's kind of transfer.
    pub fn record(
        &mut self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        sources: &[(&DeviceArray, u64, u64)],
    ) -> Result<()> {
        self.sizes = sources
            .iter()
            .map(|s| (s.2, s.2.next_multiple_of(4)))
            .collect();
        let total: u64 = self.sizes.iter().map(|s| s.1).sum();
        self.array.ensure(gpu, total)?;
        let mut offset = 0;
        for (&(array, first, _), &(_, size)) in sources.iter().zip(&self.sizes) {
            if size > 0 {
                let buffer = array.buffer();
                encoder.copy_buffer_to_buffer(buffer, first, self.array.buffer(), offset, size);
            }
            gpu.count(|c| {
                if array.mesh {
                    c.mesh_bytes_down += size;
                } else {
                    c.bytes_down += size;
                }
            });
            offset += size;
        }
        Ok(())
    }

    /// Once the submission is made: map the staging buffer and wait for the device.
    pub fn wait(&mut self, gpu: &Gpu) -> Result<()> {
        let mapping = self.request_map();
        gpu.wait()?;
        Self::mapped(mapping.recv().ok())
    }

    /// Once the submission is made: ask for the staging buffer to be mapped when it is
    /// done (at the device's next wait); the answer comes on the channel.
    pub fn request_map(&mut self) -> Mapping {
        let total: u64 = self.sizes.iter().map(|s| s.1).sum();
        let (tx, rx) = std::sync::mpsc::channel();
        self.array
            .buffer()
            .map_async(wgpu::MapMode::Read, 0..total.max(4), move |r| {
                let _ = tx.send(r);
            });
        rx
    }

    /// The answer a `Mapping` gave (None: none will come), as a result.
    pub fn mapped(answer: Option<MapAnswer>) -> Result<()> {
        answer
            .ok_or_else(|| Error::Invalid("GPU read-back was dropped".into()))?
            .map_err(|e| Error::Invalid(format!("GPU read-back: {e}")))
    }

    /// After `wait`: each range's bytes.
    pub fn take(&mut self) -> Result<Vec<Vec<u8>>> {
        let total: u64 = self.sizes.iter().map(|s| s.1).sum();
        let buffer = self.array.buffer();
        let out = {
            let view = buffer
                .get_mapped_range(0..total.max(4))
                .map_err(|e| Error::Invalid(format!("GPU read-back: {e}")))?;
            let mut out = Vec::with_capacity(self.sizes.len());
            let mut offset = 0usize;
            for &(bytes, size) in &self.sizes {
                out.push(view[offset..offset + bytes as usize].to_vec());
                offset += size as usize;
            }
            out
        };
        buffer.unmap();
        Ok(out)
    }
}
