"""LCM message values for the hardware station's Python subscribers: decoded once, never copied."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.lcm import SerializerInterface

from drake_fold.drivers.lcmtypes import lcmt_df_driver_status


class FrozenMessage:
    """A decoded LCM message that nothing mutates, held in the Context as it is.

    Drake copies an abstract value at every unrestricted update and output evaluation; for a
    plain Python message that is a ``copy.deepcopy`` of all its lists, at the device rate
    (1 kHz FRI status and Net F/T samples). Each received message is a new object, so a copy
    may share it.
    """

    __slots__ = ("msg",)

    def __init__(self, msg) -> None:
        self.msg = msg

    def __copy__(self) -> FrozenMessage:
        return self

    def __deepcopy__(self, memo) -> FrozenMessage:
        return self


class FrozenSerializer(SerializerInterface):
    """LCM (de)serializer whose values are :class:`FrozenMessage` of ``lcm_type``."""

    def __init__(self, lcm_type) -> None:
        SerializerInterface.__init__(self)
        self._type = lcm_type

    def CreateDefaultValue(self) -> AbstractValue:
        return AbstractValue.Make(FrozenMessage(self._type()))

    def Deserialize(self, buffer, abstract_value) -> None:
        abstract_value.set_value(FrozenMessage(self._type.decode(buffer)))

    def Serialize(self, abstract_value) -> bytes:
        return abstract_value.get_value().msg.encode()


def _message(value):
    """The LCM message of an input value (a FrozenMessage or a plain message)."""
    return value.msg if isinstance(value, FrozenMessage) else value


class DriverStatusSerializer(FrozenSerializer):
    """``lcmt_df_driver_status`` of one driver only: every driver shares ``DRIVER_STATUS``, and
    a subscriber keeps only the last message, so the others' are not stored."""

    def __init__(self, driver: str) -> None:
        super().__init__(lcmt_df_driver_status)
        self._driver = driver

    def Deserialize(self, buffer, abstract_value) -> None:
        try:
            msg = lcmt_df_driver_status.decode(buffer)
        except (ValueError, KeyError, IndexError):
            return
        if msg.driver == self._driver:
            abstract_value.set_value(FrozenMessage(msg))
