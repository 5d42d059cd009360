//! An in-memory CAN controller, `no_std` and allocation-free: the bus of the Cortex-M7 replay
//! (`firmware-demo/m7`) and of this crate's own tests. [`MemoryCan`] implements
//! `embedded_can::nb::Can` over two fixed-capacity frame queues, so [`crate::spin_once`] runs
//! against it exactly as against SocketCAN or a bxCAN driver.

use embedded_can::{ExtendedId, Id, StandardId};

/// A classic CAN frame (at most 8 data bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusFrame {
    id: Id,
    len: u8,
    data: [u8; 8],
    remote: bool,
}

impl BusFrame {
    /// A frame from raw parts: an 11-bit id unless `extended`; `None` for an id out of range or
    /// more than 8 bytes.
    pub fn from_raw(id: u32, extended: bool, remote: bool, data: &[u8]) -> Option<Self> {
        let id = if extended {
            Id::Extended(ExtendedId::new(id)?)
        } else {
            Id::Standard(StandardId::new(u16::try_from(id).ok()?)?)
        };
        let mut frame = if remote {
            <Self as embedded_can::Frame>::new_remote(id, data.len())?
        } else {
            <Self as embedded_can::Frame>::new(id, data)?
        };
        frame.id = id;
        Some(frame)
    }

    /// The raw id (11 or 29 bits).
    pub fn raw_id(&self) -> u32 {
        match self.id {
            Id::Standard(id) => u32::from(id.as_raw()),
            Id::Extended(id) => id.as_raw(),
        }
    }
}

impl embedded_can::Frame for BusFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        let len = u8::try_from(data.len()).ok().filter(|&n| n <= 8)?;
        let mut bytes = [0; 8];
        bytes.get_mut(..data.len())?.copy_from_slice(data);
        Some(Self {
            id: id.into(),
            len,
            data: bytes,
            remote: false,
        })
    }

    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        let len = u8::try_from(dlc).ok().filter(|&n| n <= 8)?;
        Some(Self {
            id: id.into(),
            len,
            data: [0; 8],
            remote: true,
        })
    }

    fn is_extended(&self) -> bool {
        matches!(self.id, Id::Extended(_))
    }

    fn is_remote_frame(&self) -> bool {
        self.remote
    }

    fn id(&self) -> Id {
        self.id
    }

    fn dlc(&self) -> usize {
        usize::from(self.len)
    }

    fn data(&self) -> &[u8] {
        if self.remote {
            &[]
        } else {
            self.data.get(..usize::from(self.len)).unwrap_or(&[])
        }
    }
}

/// A fixed-capacity FIFO of frames: heapless's ring buffer (`push_back` gives the frame back
/// when full, `pop_front` takes the oldest).
pub type FrameQueue<const N: usize> = heapless::Deque<BusFrame, N>;

/// The error type of [`MemoryCan`]: it has no value (a full transmit queue is `WouldBlock`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MemoryCanError {}

impl embedded_can::Error for MemoryCanError {
    fn kind(&self) -> embedded_can::ErrorKind {
        match *self {}
    }
}

/// A CAN controller whose bus is two queues: `rx` (frames waiting to be received) and `tx`
/// (frames sent). `transmit` on a full `tx` is `WouldBlock`, as a full hardware mailbox.
#[derive(Clone, Debug, Default)]
pub struct MemoryCan<const RX: usize, const TX: usize> {
    /// Frames the controller will receive, oldest first.
    pub rx: FrameQueue<RX>,
    /// Frames the controller sent, oldest first.
    pub tx: FrameQueue<TX>,
    /// Transmits to refuse with `WouldBlock` before the next one is taken (a busy mailbox, for
    /// tests of the retry path); counts down.
    pub busy: u32,
}

impl<const RX: usize, const TX: usize> embedded_can::nb::Can for MemoryCan<RX, TX> {
    type Frame = BusFrame;
    type Error = MemoryCanError;

    fn transmit(&mut self, frame: &BusFrame) -> nb::Result<Option<BusFrame>, MemoryCanError> {
        if self.busy > 0 {
            self.busy -= 1;
            return Err(nb::Error::WouldBlock);
        }
        self.tx
            .push_back(*frame)
            .map(|()| None)
            .map_err(|_| nb::Error::WouldBlock)
    }

    fn receive(&mut self) -> nb::Result<BusFrame, MemoryCanError> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}
