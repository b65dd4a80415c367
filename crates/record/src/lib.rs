//! Mission recordings: every topic as CDR with each type's `ros2msg` schema, in an MCAP file
//! (profile `ros2`) that `ros2 bag info/play`, Foxglove and the Python MCAP reader open;
//! written by `world_node --record`, read back by `argus render --mcap`.

use anyhow::{bail, Context as _, Result};
use argus_msgs::RosType;
use byteorder::LittleEndian;
use mcap::records::MessageHeader;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The CDR encapsulation header of little-endian plain CDR.
const CDR_LE: [u8; 4] = [0, 1, 0, 0];

/// An open MCAP recording.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, (u16, u32)>,
    messages: u64,
}

impl Recorder {
    /// Creates `path` (uncompressed chunks, so any MCAP reader opens it).
    pub fn create(path: &Path) -> Result<Self> {
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("ros2")
            .create(BufWriter::new(file))
            .with_context(|| format!("cannot start the MCAP file {}", path.display()))?;
        Ok(Self {
            path: path.to_owned(),
            writer,
            channels: HashMap::new(),
            messages: 0,
        })
    }

    /// Appends `msg` on `topic`, stamped `nanos` (wall clock, ns since the epoch).
    pub fn record<T: RosType + Serialize>(
        &mut self,
        topic: &str,
        msg: &T,
        nanos: u64,
    ) -> Result<()> {
        let (channel, seq) = match self.channels.get_mut(topic) {
            Some((c, s)) => {
                *s += 1;
                (*c, *s)
            }
            None => {
                let schema = self
                    .writer
                    .add_schema(T::TYPE, "ros2msg", T::schema().as_bytes())?;
                let channel = self
                    .writer
                    .add_channel(schema, topic, "cdr", &BTreeMap::new())?;
                self.channels.insert(topic.to_owned(), (channel, 0));
                (channel, 0)
            }
        };
        let mut data = CDR_LE.to_vec();
        data.extend(cdr_encoding::to_vec::<_, LittleEndian>(msg).context("cannot encode CDR")?);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: seq,
                log_time: nanos,
                publish_time: nanos,
            },
            &data,
        )?;
        self.messages += 1;
        Ok(())
    }

    /// Ends the current chunk and writes it out, so that a crash from here on leaves a file
    /// whose every message so far is readable (see [`Recording::open`]).
    pub fn flush(&mut self) -> Result<()> {
        self.writer
            .flush()
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Writes the summary and closes the file; returns the messages written.
    pub fn finish(mut self) -> Result<u64> {
        self.writer
            .finish()
            .with_context(|| format!("cannot finish {}", self.path.display()))?;
        Ok(self.messages)
    }
}

/// A recording read back into memory.
pub struct Recording {
    bytes: Vec<u8>,
    path: PathBuf,
}

impl Recording {
    /// Reads `path`. A recording cut short (its writer crashed) is read up to its last whole
    /// chunk.
    pub fn open(path: &Path) -> Result<Self> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        Ok(Self {
            bytes,
            path: path.to_owned(),
        })
    }

    /// The messages, up to the end of the file or of its last whole chunk: an unfinished
    /// file (no summary, a cut chunk) ends there, with a warning.
    fn messages(&self) -> Result<impl Iterator<Item = Result<mcap::Message<'_>>> + '_> {
        let stream = mcap::MessageStream::new_with_options(
            &self.bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .with_context(|| format!("{} is not an MCAP file", self.path.display()))?;
        let path = self.path.clone();
        let mut ended = false;
        Ok(stream.map_while(move |m| match m {
            Ok(m) => Some(Ok(m)),
            Err(e) if !ended => {
                ended = true;
                tracing::warn!(
                    "{} ends early ({e}): read up to its last whole chunk",
                    path.display()
                );
                None
            }
            Err(_) => None,
        }))
    }

    /// Every topic with its schema name and message count, sorted by topic.
    pub fn topics(&self) -> Result<Vec<(String, String, u64)>> {
        let mut topics: BTreeMap<String, (String, u64)> = BTreeMap::new();
        for m in self.messages()? {
            let m = m.with_context(|| format!("in {}", self.path.display()))?;
            let schema = m
                .channel
                .schema
                .as_ref()
                .map_or(String::new(), |s| s.name.clone());
            topics
                .entry(m.channel.topic.clone())
                .or_insert((schema, 0))
                .1 += 1;
        }
        Ok(topics.into_iter().map(|(t, (s, n))| (t, s, n)).collect())
    }

    /// The messages of `topic`, decoded as `T` (whose type must be the channel's schema), with
    /// their log times.
    pub fn decode<T: RosType + DeserializeOwned>(&self, topic: &str) -> Result<Vec<(u64, T)>> {
        let mut out = Vec::new();
        for m in self.messages()? {
            let m = m.with_context(|| format!("in {}", self.path.display()))?;
            if m.channel.topic != topic {
                continue;
            }
            let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
            if schema != T::TYPE || m.channel.message_encoding != "cdr" {
                bail!(
                    "{}: topic {topic} holds {schema} ({}), not {} (cdr)",
                    self.path.display(),
                    m.channel.message_encoding,
                    T::TYPE
                );
            }
            out.push((
                m.log_time,
                decode_cdr(&m.data)
                    .with_context(|| format!("{topic} in {}", self.path.display()))?,
            ));
        }
        Ok(out)
    }
}

/// Decodes one CDR sample (little-endian plain CDR, with its encapsulation header).
pub fn decode_cdr<T: DeserializeOwned>(data: &[u8]) -> Result<T> {
    match data {
        [0, 1, _, _, body @ ..] => Ok(cdr_encoding::from_bytes::<T, LittleEndian>(body)
            .context("cannot decode CDR")?
            .0),
        _ => bail!(
            "not little-endian plain CDR (header {:?})",
            &data[..data.len().min(4)]
        ),
    }
}
