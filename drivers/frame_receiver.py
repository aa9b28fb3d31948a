"""The validation every received frame passes before any of its values is trusted."""

from __future__ import annotations

import can

from drivers.message_codec import FRAME_LENGTH, MessageCodec
from drivers.message_state import MessageState, RejectReason


def receive_frame(codec: MessageCodec, state: MessageState, message: can.Message,
                  scratch: list[float]) -> bool:
    """Validate ``message`` and decode it into ``scratch``; count any reject in ``state``.

    Order: frame type, DLC, CRC, ranges, then the counter (last, because accepting a
    counter changes the state). True when the frame is accepted.
    """
    if (message.is_extended_id or message.is_remote_frame or message.is_fd
            or message.is_error_frame):
        state.reject(RejectReason.WRONG_FRAME_TYPE)
        return False
    if message.dlc != FRAME_LENGTH:
        state.reject(RejectReason.BAD_DLC)
        return False
    reason = codec.decode_into(message.data, scratch)
    if reason is not None:
        state.reject(reason)
        return False
    return state.accept_counter(message.data[1] & 0x0F, message.timestamp)


def state_for(codec: MessageCodec) -> MessageState:
    return MessageState(frame_id=codec.frame_id, name=codec.name)
