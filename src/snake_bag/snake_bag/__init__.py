"""rosbag2 (Jazzy) MCAP bags from raw CDR bytes: write, read, summarise and recover.

No rclpy here: the writer takes serialized messages (``bytes`` as a raw subscription delivers
them) and the reader gives them back; message definitions come from the installed ``.msg``
files (:mod:`snake_bag.msgdefs`).

Bag layout (what ``ros2 bag record -s mcap`` writes in Jazzy)::

    NAME/                     the bag folder
      NAME_0.mcap             MCAP file, profile "ros2" (NAME_1.mcap, ... after a split)
      metadata.yaml           rosbag2_bagfile_information, version 9, written on close

The library stands on mcap (records, writer, summary, chunk decompression), PyYAML (all YAML
text) and rosbags (the QoS policy table). Its modules, one job each:

- :mod:`.writer`: :class:`BagWriter` (MCAP records as rosbag2 writes them; crash safety by
  periodic flushing);
- :mod:`.reader`: :func:`read_bag`, the bag folder and the log-time merge over its files;
- :mod:`.mcap_file`: one MCAP file's index, read from its summary through mcap's reader;
- :mod:`.scan`: reading files that mcap's readers refuse (killed, cut off, damaged);
- :mod:`.recovery`: :func:`recover_bag` rewrites such files for ROS tools;
- :mod:`.info`: :func:`bag_info`, :func:`format_info`;
- :mod:`.metadata`: metadata.yaml (version 9) and its YAML; :mod:`.qos`: offered QoS profiles;
- :mod:`.errors`: :class:`BagError`, :class:`BagWarning`.
"""

from snake_bag.errors import BagError, BagWarning
from snake_bag.info import bag_info, format_info
from snake_bag.metadata import METADATA_VERSION
from snake_bag.qos import DEFAULT_QOS_PROFILE, qos_profiles_to_dicts, qos_profiles_yaml
from snake_bag.reader import BagMessage, read_bag
from snake_bag.recovery import FileRecovery, RecoveryReport, recover_bag
from snake_bag.writer import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_COMPRESSION,
    DEFAULT_FLUSH_PERIOD_S,
    BagWriter,
)

__all__ = [
    "BagError",
    "BagWarning",
    "BagMessage",
    "BagWriter",
    "RecoveryReport",
    "FileRecovery",
    "read_bag",
    "bag_info",
    "recover_bag",
    "format_info",
    "qos_profiles_to_dicts",
    "qos_profiles_yaml",
    "DEFAULT_COMPRESSION",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_FLUSH_PERIOD_S",
    "DEFAULT_QOS_PROFILE",
    "METADATA_VERSION",
]
