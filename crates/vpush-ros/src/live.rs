//! A live ROS 2 node without a ROS installation, over RustDDS (feature `live`): the depth camera's image and
//! info and `/tf`, `/tf_static` in, the map as `grid_map_msgs/GridMap` and `nav_msgs/OccupancyGrid` and the next
//! view as `geometry_msgs/PoseStamped` out, under ROS 2's DDS names (`rt/` topics,
//! `pkg::msg::dds_::Type_` types) so rmw implementations (Cyclone DDS, Fast DDS) and their tools see it.
//!
//! Messages cross the DDS layer as raw CDR and are decoded here with [`crate::cdr`], so a malformed message is
//! an error naming its topic rather than a sample lost inside the stack. Same-host peers are found over
//! loopback even where `lo` has no multicast (RustDDS also announces to the well-known unicast ports of
//! `127.0.0.1`): a Cyclone DDS peer needs `Peers` = `127.0.0.1` in its configuration there.

use std::marker::PhantomData;
use std::time::Duration;

use rustdds::mio1::{Events, Interest, Poll, Token};
use rustdds::no_key::{
    DataReader, DataWriter, Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter,
};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder,
    RepresentationIdentifier, TopicKind,
};

use crate::config::RosConfig;
use crate::msgs::{CameraInfo, GridMap, Image, OccupancyGrid, PoseStamped, RosMessage, TfMessage};
use crate::RosError;

/// A message's CDR as DDS carries it: the fields, and their byte order from the encapsulation.
#[derive(Clone, Debug)]
pub struct RawCdr {
    body: Vec<u8>,
    little_endian: bool,
}

/// Passes CDR through RustDDS untouched, for messages of type `M`.
pub struct CdrPassThrough<M>(PhantomData<M>);

/// Never fails: decoding happens after the take, where errors can name the topic.
#[derive(Clone, Copy, Debug)]
pub struct RawDecoder;

/// The error type RustDDS requires of a decoder that cannot fail.
#[derive(Debug, thiserror::Error)]
#[error("unreachable")]
pub struct NoError;

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = NoError;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, NoError> {
        Ok(RawCdr {
            body: input_bytes.to_vec(),
            little_endian: encoding != RepresentationIdentifier::CDR_BE,
        })
    }
}

impl<M> DeserializerAdapter<RawCdr> for CdrPassThrough<M> {
    type Error = NoError;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl<M> DefaultDecoder<RawCdr> for CdrPassThrough<M> {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<M: RosMessage> SerializerAdapter<M> for CdrPassThrough<M> {
    type Error = NoError;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &M) -> Result<rustdds::bytes::Bytes, NoError> {
        // The writer's bytes start with the little-endian encapsulation header, which DDS sends itself.
        Ok(rustdds::bytes::Bytes::from(value.to_cdr()).slice(4..))
    }
}

/// The DDS topic of a ROS 2 topic: `rt` then the absolute name.
pub fn dds_topic_name(ros_topic: &str) -> String {
    format!("rt/{}", ros_topic.trim_start_matches('/'))
}

/// The DDS type of a ROS 2 message type: `sensor_msgs/msg/Image` is `sensor_msgs::msg::dds_::Image_`.
pub fn dds_type_name(ros_type: &str) -> String {
    let (package, name) = ros_type
        .rsplit_once('/')
        .map_or(("", ros_type), |(p, n)| (p, n));
    format!("{}::dds_::{name}_", package.replace('/', "::"))
}

/// What the node receives.
#[derive(Debug)]
pub enum Incoming {
    /// A depth image.
    Depth(Image),
    /// The camera's info.
    Info(Box<CameraInfo>),
    /// Transforms; `fixed` for `/tf_static`.
    Tf {
        /// The transforms.
        message: TfMessage,
        /// From `/tf_static`.
        fixed: bool,
    },
}

type RawReader = DataReader<RawCdr, CdrPassThrough<()>>;

/// What a subscription's raw messages become.
type DecodeFn = fn(&RawCdr) -> Result<Incoming, RosError>;

/// One subscription: its topic, what its messages become, and the reader.
struct Input {
    topic: String,
    decode: DecodeFn,
    reader: RawReader,
}

/// Most samples taken from one reader per wake: a flood cannot starve the other topics.
const MAX_TAKE_PER_WAKE: usize = 64;

/// The node's DDS participant, its subscriptions and its publishers.
pub struct RosNode {
    // Kept alive for the readers and writers.
    _participant: DomainParticipant,
    poll: Poll,
    events: Events,
    inputs: Vec<Input>,
    map: DataWriter<GridMap, CdrPassThrough<GridMap>>,
    occupancy: DataWriter<OccupancyGrid, CdrPassThrough<OccupancyGrid>>,
    next_view: DataWriter<PoseStamped, CdrPassThrough<PoseStamped>>,
}

fn dds_error(what: &str, e: impl std::fmt::Display) -> RosError {
    RosError::Dds(format!("{what}: {e}"))
}

/// Reliable, the last `depth` messages kept for late joiners: as a map server publishes (1), as tf2's static
/// broadcaster offers `/tf_static`.
fn latched(depth: i32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(100),
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth })
        .build()
}

/// Best effort matches every publisher, reliable or not (ROS 2's sensor-data profile).
fn sensor(depth: i32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
        .build()
}

fn decode_depth(raw: &RawCdr) -> Result<Incoming, RosError> {
    Image::from_cdr_body(&raw.body, raw.little_endian).map(Incoming::Depth)
}

fn decode_info(raw: &RawCdr) -> Result<Incoming, RosError> {
    CameraInfo::from_cdr_body(&raw.body, raw.little_endian).map(|i| Incoming::Info(Box::new(i)))
}

fn decode_tf(raw: &RawCdr) -> Result<Incoming, RosError> {
    TfMessage::from_cdr_body(&raw.body, raw.little_endian).map(|message| Incoming::Tf {
        message,
        fixed: false,
    })
}

fn decode_tf_static(raw: &RawCdr) -> Result<Incoming, RosError> {
    TfMessage::from_cdr_body(&raw.body, raw.little_endian).map(|message| Incoming::Tf {
        message,
        fixed: true,
    })
}

impl RosNode {
    /// Joins `config.domain_id` with the subscriptions and publications of `config`.
    pub fn new(config: &RosConfig) -> Result<Self, RosError> {
        config.validate()?;
        let participant = DomainParticipantBuilder::new(config.domain_id)
            .build()
            .map_err(|e| dds_error(&format!("DDS domain {}", config.domain_id), e))?;
        let subscriber = participant
            .create_subscriber(&sensor(1))
            .map_err(|e| dds_error("DDS subscriber", e))?;
        let publisher = participant
            .create_publisher(&latched(1))
            .map_err(|e| dds_error("DDS publisher", e))?;
        let subscriptions: [(&str, &str, QosPolicies, DecodeFn); 4] = [
            (&config.depth_topic, Image::TYPE, sensor(4), decode_depth),
            (
                &config.camera_info_topic,
                CameraInfo::TYPE,
                sensor(4),
                decode_info,
            ),
            ("/tf", TfMessage::TYPE, sensor(100), decode_tf),
            (
                "/tf_static",
                TfMessage::TYPE,
                latched(100),
                decode_tf_static,
            ),
        ];
        let poll = Poll::new().map_err(|e| dds_error("poll", e))?;
        let mut inputs = Vec::new();
        for (i, (topic, ros_type, qos, decode)) in subscriptions.into_iter().enumerate() {
            let dds_topic = participant
                .create_topic(
                    dds_topic_name(topic),
                    dds_type_name(ros_type),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(|e| dds_error(topic, e))?;
            let mut reader = subscriber
                .create_datareader_no_key::<RawCdr, CdrPassThrough<()>>(&dds_topic, Some(qos))
                .map_err(|e| dds_error(topic, e))?;
            poll.registry()
                .register(&mut reader, Token(i), Interest::READABLE)
                .map_err(|e| dds_error(topic, e))?;
            inputs.push(Input {
                topic: topic.to_string(),
                decode,
                reader,
            });
        }
        let writer = |topic: &str, ros_type: &str| {
            participant
                .create_topic(
                    dds_topic_name(topic),
                    dds_type_name(ros_type),
                    &latched(1),
                    TopicKind::NoKey,
                )
                .map_err(|e| dds_error(topic, e))
        };
        let map_topic = writer(&config.map_topic, GridMap::TYPE)?;
        let occupancy_topic = writer(&config.occupancy_topic, OccupancyGrid::TYPE)?;
        let view_topic = writer(&config.next_view_topic, PoseStamped::TYPE)?;
        Ok(Self {
            map: publisher
                .create_datawriter_no_key(&map_topic, None)
                .map_err(|e| dds_error(&config.map_topic, e))?,
            occupancy: publisher
                .create_datawriter_no_key(&occupancy_topic, None)
                .map_err(|e| dds_error(&config.occupancy_topic, e))?,
            next_view: publisher
                .create_datawriter_no_key(&view_topic, None)
                .map_err(|e| dds_error(&config.next_view_topic, e))?,
            _participant: participant,
            poll,
            events: Events::with_capacity(16),
            inputs,
        })
    }

    /// Waits at most `timeout` for messages, then returns all that have arrived, each decoded or the error
    /// that names its topic.
    pub fn receive(&mut self, timeout: Duration) -> Vec<Result<Incoming, RosError>> {
        if let Err(e) = self.poll.poll(&mut self.events, Some(timeout)) {
            if e.kind() != std::io::ErrorKind::Interrupted {
                return vec![Err(dds_error("poll", e))];
            }
        }
        let mut out = Vec::new();
        // Readiness is edge-triggered: every reader is drained, not only those that woke the poll.
        for input in &mut self.inputs {
            for _ in 0..MAX_TAKE_PER_WAKE {
                match input.reader.take_next_sample() {
                    Ok(Some(sample)) => {
                        out.push((input.decode)(sample.value()).map_err(|e| RosError::Topic {
                            topic: input.topic.clone(),
                            why: e.to_string(),
                        }))
                    }
                    Ok(None) => break,
                    Err(e) => {
                        out.push(Err(dds_error(&input.topic, e)));
                        break;
                    }
                }
            }
        }
        out
    }

    /// Publishes the map.
    pub fn publish_map(&self, map: GridMap, occupancy: OccupancyGrid) -> Result<(), RosError> {
        self.map
            .write(map, None)
            .map_err(|e| dds_error("grid map", e))?;
        self.occupancy
            .write(occupancy, None)
            .map_err(|e| dds_error("occupancy grid", e))
    }

    /// Publishes the next view.
    pub fn publish_next_view(&self, pose: PoseStamped) -> Result<(), RosError> {
        self.next_view
            .write(pose, None)
            .map_err(|e| dds_error("next view", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_names_map_to_the_dds_names_rmw_implementations_use() {
        assert_eq!(
            dds_topic_name("/camera/depth/image_rect_raw"),
            "rt/camera/depth/image_rect_raw"
        );
        assert_eq!(
            dds_type_name("sensor_msgs/msg/Image"),
            "sensor_msgs::msg::dds_::Image_"
        );
        assert_eq!(
            dds_type_name("grid_map_msgs/msg/GridMap"),
            "grid_map_msgs::msg::dds_::GridMap_"
        );
    }
}
