"""Bag reading and writing without a ROS runtime (rosbags + numpy), and the contract's arrays."""

from suspension_analysis.io.arrays import (
    ImuArrays,
    NavSatFixArrays,
    SessionArrays,
    SteerArrays,
    TravelArrays,
    TwistArrays,
)
from suspension_analysis.io.contract import read_session, write_input_bag
from suspension_analysis.io.errors import (
    BagError,
    BagFormatError,
    BagMetadataError,
    BagNotFoundError,
    BagTruncatedError,
    EmptyBagError,
    MessageDecodeError,
    MissingTopicError,
    TopicTypeError,
)
from suspension_analysis.io.reader import Bag, TopicData, read_bag
from suspension_analysis.io.writer import TopicStream, write_bag

__all__ = [
    "Bag", "BagError", "BagFormatError", "BagMetadataError", "BagNotFoundError", "BagTruncatedError",
    "EmptyBagError", "ImuArrays", "MessageDecodeError", "MissingTopicError", "NavSatFixArrays",
    "SessionArrays", "SteerArrays", "TopicData", "TopicStream", "TopicTypeError", "TravelArrays", "TwistArrays",
    "read_bag", "read_session", "write_bag", "write_input_bag",
]
