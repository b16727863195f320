//! MAVLink framing: bytes in, validated frames out, with every rejection counted.
//!
//! rust-mavlink's own readers skip bad frames silently. We need to *count* wrong CRCs,
//! truncated frames, unknown message ids and frames that fail to decode (issue 5: "ignored
//! and counted"), so the framing is done here, sans-I/O, on top of the crate's CRC and
//! payload parsers. The decoder takes whatever the transport delivered (a UDP datagram or a
//! chunk of a TCP/serial stream) and yields frames; it never panics on any input.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MAV_STX, MAV_STX_V2, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};

/// Everything the decoder saw, counted. Monotonic; never reset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeCounters {
    /// Frames that passed CRC and decoded.
    pub frames_ok: u64,
    /// Frames whose checksum did not match.
    pub bad_crc: u64,
    /// Frames with an id this dialect does not know (CRC cannot be checked).
    pub unknown_message: u64,
    /// Frames with a valid CRC whose payload failed to decode (e.g. an out-of-range enum).
    pub parse_error: u64,
    /// Truncated frames, unknown incompatibility flags, oversized payloads.
    pub malformed: u64,
    /// Bytes skipped while searching for a start-of-frame marker.
    pub garbage_bytes: u64,
}

/// How the transport delivers bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framing {
    /// Each `push` is one whole datagram: a frame never continues in the next one.
    Datagram,
    /// Bytes of a stream (TCP, serial): a frame may be split across pushes.
    Stream,
}

/// One decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Sender system/component and sequence.
    pub header: MavHeader,
    /// Protocol version the frame arrived in.
    pub version: MavlinkVersion,
    /// The decoded message.
    pub message: MavMessage,
}

const V2_HEADER: usize = 10; // STX + 9 header bytes
const V1_HEADER: usize = 6; // STX + 5 header bytes
const CHECKSUM: usize = 2;
const SIGNATURE: usize = 13;
const IFLAG_SIGNED: u8 = 0x01;
/// A stream buffer bigger than this without a frame is garbage: drop it.
const MAX_BUFFER: usize = 64 * 1024;

/// Sans-I/O MAVLink v1/v2 decoder with rejection counters.
#[derive(Debug)]
pub struct Decoder {
    framing: Framing,
    buffer: Vec<u8>,
    counters: DecodeCounters,
}

#[allow(clippy::large_enum_variant)] // one per frame, moved straight out: boxing would only add an allocation
enum Step {
    /// A frame (or a rejection) was consumed; go on.
    Consumed(Option<Frame>),
    /// More bytes are needed.
    NeedMore,
}

impl Decoder {
    /// A decoder for the given transport framing.
    pub fn new(framing: Framing) -> Self {
        Self { framing, buffer: Vec::new(), counters: DecodeCounters::default() }
    }

    /// Counters so far.
    pub fn counters(&self) -> DecodeCounters {
        self.counters
    }

    /// Feed bytes; returns every complete, valid frame they finish.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Frame> {
        self.buffer.extend_from_slice(bytes);
        let mut frames = Vec::new();
        loop {
            match self.step() {
                Step::Consumed(Some(frame)) => frames.push(frame),
                Step::Consumed(None) => {}
                Step::NeedMore => break,
            }
        }
        match self.framing {
            Framing::Datagram => {
                if !self.buffer.is_empty() {
                    // A datagram that ends inside a frame: that frame is truncated.
                    self.counters.malformed += 1;
                    self.buffer.clear();
                }
            }
            Framing::Stream => {
                if self.buffer.len() > MAX_BUFFER {
                    self.counters.garbage_bytes += self.buffer.len() as u64;
                    self.buffer.clear();
                }
            }
        }
        frames
    }

    fn skip(&mut self, n: usize) {
        let n = n.min(self.buffer.len());
        self.buffer.drain(..n);
    }

    /// Skip a rejected candidate: the whole frame in a datagram, one byte in a stream
    /// (a false start-of-frame inside garbage must not swallow the real frame after it).
    fn reject(&mut self, frame_len: usize) -> Step {
        match self.framing {
            Framing::Datagram => self.skip(frame_len),
            Framing::Stream => self.skip(1),
        }
        Step::Consumed(None)
    }

    fn step(&mut self) -> Step {
        let Some(start) = self.buffer.iter().position(|&b| b == MAV_STX_V2 || b == MAV_STX) else {
            self.counters.garbage_bytes += self.buffer.len() as u64;
            self.buffer.clear();
            return Step::NeedMore;
        };
        if start > 0 {
            self.counters.garbage_bytes += start as u64;
            self.skip(start);
        }
        if self.buffer[0] == MAV_STX_V2 { self.step_v2() } else { self.step_v1() }
    }

    fn step_v2(&mut self) -> Step {
        if self.buffer.len() < V2_HEADER {
            return Step::NeedMore;
        }
        let payload_len = usize::from(self.buffer[1]);
        let incompat = self.buffer[2];
        if incompat & !IFLAG_SIGNED != 0 {
            // Unknown incompatibility flag: the spec says drop the frame.
            self.counters.malformed += 1;
            return self.reject(1);
        }
        let signature = if incompat & IFLAG_SIGNED != 0 { SIGNATURE } else { 0 };
        let total = V2_HEADER + payload_len + CHECKSUM + signature;
        if self.buffer.len() < total {
            return Step::NeedMore;
        }
        let msgid = u32::from_le_bytes([self.buffer[7], self.buffer[8], self.buffer[9], 0]);
        let header = MavHeader {
            sequence: self.buffer[4],
            system_id: u32::from(self.buffer[5]),
            component_id: self.buffer[6],
        };
        let crc_end = V2_HEADER + payload_len;
        self.finish(msgid, header, MavlinkVersion::V2, 1..crc_end, V2_HEADER..crc_end, total)
    }

    fn step_v1(&mut self) -> Step {
        if self.buffer.len() < V1_HEADER {
            return Step::NeedMore;
        }
        let payload_len = usize::from(self.buffer[1]);
        let total = V1_HEADER + payload_len + CHECKSUM;
        if self.buffer.len() < total {
            return Step::NeedMore;
        }
        let msgid = u32::from(self.buffer[5]);
        let header = MavHeader {
            sequence: self.buffer[2],
            system_id: u32::from(self.buffer[3]),
            component_id: self.buffer[4],
        };
        let crc_end = V1_HEADER + payload_len;
        self.finish(msgid, header, MavlinkVersion::V1, 1..crc_end, V1_HEADER..crc_end, total)
    }

    fn finish(
        &mut self,
        msgid: u32,
        header: MavHeader,
        version: MavlinkVersion,
        crc_range: std::ops::Range<usize>,
        payload_range: std::ops::Range<usize>,
        total: usize,
    ) -> Step {
        if MavMessage::default_message_from_id(msgid).is_none() {
            self.counters.unknown_message += 1;
            return self.reject(total);
        }
        let extra = MavMessage::extra_crc(msgid);
        let computed = mavlink::calculate_crc(&self.buffer[crc_range.clone()], extra);
        let end = crc_range.end;
        let received = u16::from_le_bytes([self.buffer[end], self.buffer[end + 1]]);
        if computed != received {
            self.counters.bad_crc += 1;
            return self.reject(total);
        }
        let parsed = MavMessage::parse(version, msgid, &self.buffer[payload_range]);
        self.skip(total);
        match parsed {
            Ok(message) => {
                self.counters.frames_ok += 1;
                Step::Consumed(Some(Frame { header, version, message }))
            }
            Err(_) => {
                self.counters.parse_error += 1;
                Step::Consumed(None)
            }
        }
    }
}

/// Serialize one message as a MAVLink 2 frame (unsigned).
pub fn encode_v2(header: MavHeader, message: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(header, message);
    raw.raw_bytes().to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType,
    };

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 7,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    fn header(sys: u32) -> MavHeader {
        MavHeader { system_id: sys, component_id: 1, sequence: 9 }
    }

    #[test]
    fn round_trip_datagram() {
        let bytes = encode_v2(header(3), &heartbeat());
        let mut d = Decoder::new(Framing::Datagram);
        let frames = d.push(&bytes);
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].header.system_id, 3);
        assert_eq!(frames[0].message, heartbeat());
        assert_eq!(d.counters().frames_ok, 1);
    }

    #[test]
    fn wrong_crc_is_counted_and_dropped() {
        let mut bytes = encode_v2(header(1), &heartbeat());
        let last = bytes.len() - 1;
        bytes[last] ^= 0xff;
        let mut d = Decoder::new(Framing::Datagram);
        assert!(d.push(&bytes).is_empty());
        assert_eq!(d.counters().bad_crc, 1);
        assert_eq!(d.counters().frames_ok, 0);
    }

    #[test]
    fn truncated_and_garbage_are_counted() {
        let bytes = encode_v2(header(1), &heartbeat());
        let mut d = Decoder::new(Framing::Datagram);
        assert!(d.push(&bytes[..bytes.len() - 3]).is_empty());
        assert_eq!(d.counters().malformed, 1);
        assert!(d.push(&[1, 2, 3, 4]).is_empty());
        assert_eq!(d.counters().garbage_bytes, 4);
        // A valid frame after all that still decodes.
        assert_eq!(d.push(&bytes).len(), 1);
    }

    #[test]
    fn stream_reassembles_split_frames_and_resyncs() {
        let a = encode_v2(header(1), &heartbeat());
        let mut stream = vec![0x00, 0xFD, 0x42]; // garbage with a false start marker
        stream.extend_from_slice(&a);
        stream.extend_from_slice(&a);
        let mut d = Decoder::new(Framing::Stream);
        let mut got = 0;
        for chunk in stream.chunks(5) {
            got += d.push(chunk).len();
        }
        assert_eq!(got, 2);
    }

    #[test]
    fn unknown_id_counted() {
        let mut bytes = encode_v2(header(1), &heartbeat());
        // message id 0x00ABCD is not in any dialect we know
        bytes[7] = 0xCD;
        bytes[8] = 0xAB;
        let mut d = Decoder::new(Framing::Datagram);
        assert!(d.push(&bytes).is_empty());
        assert_eq!(d.counters().unknown_message, 1);
    }

    #[test]
    fn random_bytes_never_panic() {
        // A deterministic pseudo-random byte soup, heavy in start markers.
        let mut x: u32 = 12345;
        let mut d = Decoder::new(Framing::Stream);
        for _ in 0..2000 {
            let mut chunk = Vec::new();
            for _ in 0..37 {
                x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                let b = (x >> 16) as u8;
                chunk.push(if b.is_multiple_of(7) { 0xFD } else { b });
            }
            let _ = d.push(&chunk);
        }
        let c = d.counters();
        assert!(c.garbage_bytes + c.bad_crc + c.unknown_message + c.malformed > 0);
    }
}
