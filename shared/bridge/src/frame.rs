//! The frames of the one ordered stream in each direction (sans-IO). Every
//! sample the bridge relays is one frame; the stream's order is the
//! causality argument of docs/DECISIONS.md (a grant after the inbox samples
//! it depends on, a done after everything its federate published before
//! it), so one key and one publisher carry every kind.

use super::raw::{self, Plain};
use auvsim_ipc::wire::{DoneHeader, GrantHeader, WireEnvelope, WireGrantEntry, WireReport};

/// The largest file that crosses the link (part files, campaign.json).
pub const MAX_FILE: usize = 1 << 30;
/// The longest name or message that crosses it.
const MAX_TEXT: usize = 64 * 1024;

/// One relayed sample or control message; [`Frame::encode`] and
/// [`Frame::decode`] are its bytes on the stream.
#[derive(Clone, Debug, PartialEq)]
pub enum Frame {
    /// Near → far, first: the role to play and the run-folder files it reads.
    Start {
        /// The role, as `--role` spells it (e.g. `auv:2`).
        role: String,
        /// (file name, contents) of each run-folder file sent.
        files: Vec<(String, Vec<u8>)>,
    },
    /// An inbox sample for federate `to`.
    Inbox {
        /// The receiving federate's id.
        to: u16,
        /// The sample's messages, as on the wire.
        messages: Vec<WireEnvelope>,
    },
    /// A grant sample for federate `to` (the clock's, or a hand-over).
    Grant {
        /// The granted federate's id.
        to: u16,
        /// The grant sample's header.
        header: GrantHeader,
        /// The grant's per-slot entries.
        entries: Vec<WireGrantEntry>,
    },
    /// Far → near: the remote federate's done sample.
    Done {
        /// The done sample's header.
        header: DoneHeader,
        /// The done's per-slot reports.
        reports: Vec<WireReport>,
    },
    /// Far → near: one of the federate's part files, at the session's end.
    Part {
        /// The file's name in the parts folder.
        name: String,
        /// Its contents.
        bytes: Vec<u8>,
    },
    /// Far → near: the session failed (its own words; the federate's error
    /// file, if any, comes as a `Part` before it).
    Failed {
        /// Why, in the far side's words.
        why: String,
    },
    /// Near → far: every frame arrived; the session may end.
    Bye,
    /// Either way, a few times a second: the link lives (the receiver
    /// names it lost after [`crate::link::SILENCE`] without any frame).
    Beat,
}

const START: u8 = 1;
const INBOX: u8 = 2;
const GRANT: u8 = 3;
const DONE: u8 = 4;
const PART: u8 = 5;
const FAILED: u8 = 6;
const BYE: u8 = 7;
pub(crate) const BEAT: u8 = 8;

impl Frame {
    /// The frame's bytes: a one-byte tag, then its fields (ids and counts
    /// little-endian, texts and files after a u64 length, wire structs as
    /// their own bytes, [`raw`]).
    pub fn encode(&self) -> Vec<u8> {
        let mut o = Vec::new();
        match self {
            Frame::Start { role, files } => {
                o.push(START);
                text(role, &mut o);
                o.extend_from_slice(&(files.len() as u32).to_le_bytes());
                for (name, bytes) in files {
                    text(name, &mut o);
                    blob(bytes, &mut o);
                }
            }
            Frame::Inbox { to, messages } => {
                o.push(INBOX);
                o.extend_from_slice(&to.to_le_bytes());
                raw::put(messages, &mut o);
            }
            Frame::Grant { to, header, entries } => {
                o.push(GRANT);
                o.extend_from_slice(&to.to_le_bytes());
                raw::put(std::slice::from_ref(header), &mut o);
                raw::put(entries, &mut o);
            }
            Frame::Done { header, reports } => {
                o.push(DONE);
                raw::put(std::slice::from_ref(header), &mut o);
                raw::put(reports, &mut o);
            }
            Frame::Part { name, bytes } => {
                o.push(PART);
                text(name, &mut o);
                blob(bytes, &mut o);
            }
            Frame::Failed { why } => {
                o.push(FAILED);
                text(why, &mut o);
            }
            Frame::Bye => o.push(BYE),
            Frame::Beat => o.push(BEAT),
        }
        o
    }

    /// The frame of `bytes`, or what is wrong with them.
    pub fn decode(bytes: &[u8]) -> Result<Frame, String> {
        let (&tag, rest) = bytes.split_first().ok_or("an empty frame")?;
        let mut r = Reader(rest);
        let f = match tag {
            START => {
                let role = r.text()?;
                let n = r.u32()? as usize;
                let mut files = Vec::new();
                for _ in 0..n {
                    files.push((r.text()?, r.blob()?.to_vec()));
                }
                Frame::Start { role, files }
            }
            INBOX => Frame::Inbox { to: r.u16()?, messages: r.all()? },
            GRANT => Frame::Grant { to: r.u16()?, header: r.one()?, entries: r.all()? },
            DONE => Frame::Done { header: r.one()?, reports: r.all()? },
            PART => Frame::Part { name: r.text()?, bytes: r.blob()?.to_vec() },
            FAILED => Frame::Failed { why: r.text()? },
            BYE => Frame::Bye,
            BEAT => Frame::Beat,
            t => return Err(format!("a frame of unknown kind {t}")),
        };
        if !r.0.is_empty() {
            return Err(format!("{} bytes after a frame", r.0.len()));
        }
        Ok(f)
    }
}

fn text(s: &str, o: &mut Vec<u8>) {
    blob(s.as_bytes(), o)
}

fn blob(b: &[u8], o: &mut Vec<u8>) {
    o.extend_from_slice(&(b.len() as u64).to_le_bytes());
    o.extend_from_slice(b);
}

struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.0.len() < n {
            return Err(format!("a frame cut short ({} bytes where {n} were due)", self.0.len()));
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    fn u16(&mut self) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.take(2)?.try_into().map_err(|_| "u16")?))
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().map_err(|_| "u32")?))
    }
    fn blob(&mut self) -> Result<&'a [u8], String> {
        let n = u64::from_le_bytes(self.take(8)?.try_into().map_err(|_| "u64")?);
        if n > MAX_FILE as u64 {
            return Err(format!("a field of {n} bytes (at most {MAX_FILE})"));
        }
        self.take(n as usize)
    }
    fn text(&mut self) -> Result<String, String> {
        let b = self.blob()?;
        if b.len() > MAX_TEXT {
            return Err(format!("a name of {} bytes (at most {MAX_TEXT})", b.len()));
        }
        String::from_utf8(b.to_vec()).map_err(|_| "a name that is not UTF-8".to_string())
    }
    fn one<T: Plain>(&mut self) -> Result<T, String> {
        let b = self.take(std::mem::size_of::<T>())?;
        raw::get::<T>(b).and_then(|v| v.first().copied()).ok_or_else(|| "a header cut short".to_string())
    }
    /// Every remaining byte as values of `T`.
    fn all<T: Plain>(&mut self) -> Result<Vec<T>, String> {
        let rest = std::mem::take(&mut self.0);
        raw::get::<T>(rest).ok_or_else(|| format!("{} bytes, not a whole number of samples", rest.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames() -> Vec<Frame> {
        let env = WireEnvelope { from: 1, to: 5, sent_us: 42, ..Default::default() };
        vec![
            Frame::Start { role: "auv:2".into(), files: vec![("campaign.json".into(), b"[]".to_vec())] },
            Frame::Inbox { to: 5, messages: vec![env, env] },
            Frame::Inbox { to: 5, messages: vec![] },
            Frame::Grant {
                to: 5,
                header: GrantHeader::round(7, 0),
                entries: vec![WireGrantEntry { slot: 3, kind: 2, ..Default::default() }],
            },
            Frame::Done {
                header: DoneHeader { round: u64::MAX, from: 5, grantor: 0xFFFF, protocol: 2 },
                reports: vec![WireReport { slot: 1, ..Default::default() }],
            },
            Frame::Part { name: "auv-2.trace.jsonl".into(), bytes: vec![0, 1, 2] },
            Frame::Failed { why: "it died".into() },
            Frame::Bye,
            Frame::Beat,
        ]
    }

    #[test]
    fn every_frame_round_trips() {
        for f in frames() {
            assert_eq!(Frame::decode(&f.encode()), Ok(f));
        }
    }

    #[test]
    fn any_cut_or_extra_byte_is_named_not_a_panic() {
        for f in frames() {
            let b = f.encode();
            for n in 0..b.len() {
                // A cut frame either fails or (raw tails) decodes fewer items; never panics.
                let _ = Frame::decode(&b[..n]);
            }
            let mut longer = b.clone();
            longer.push(0);
            if !matches!(f, Frame::Inbox { .. } | Frame::Grant { .. } | Frame::Done { .. }) {
                assert!(Frame::decode(&longer).is_err(), "{f:?}");
            } else {
                assert!(Frame::decode(&longer).unwrap_err().contains("whole number"));
            }
        }
        assert_eq!(Frame::decode(&[]), Err("an empty frame".into()));
        assert!(Frame::decode(&[99]).unwrap_err().contains("unknown kind 99"));
        let mut huge = vec![PART];
        huge.extend_from_slice(&u64::MAX.to_le_bytes());
        assert!(Frame::decode(&huge).unwrap_err().contains("at most"));
    }
}
