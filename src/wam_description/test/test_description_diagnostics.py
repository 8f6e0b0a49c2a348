"""The /diagnostics message written straight to CDR, against rclpy's own serializer."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from wam_description.diagnostics import ERROR, OK, STALE, WARN, Status, serialized_array

texts = st.text(max_size=12)  # any Unicode, empty included: every padding case
statuses = st.lists(
    st.builds(
        Status,
        st.sampled_from([OK, WARN, ERROR, STALE]),
        texts,
        texts,
        texts,
        st.lists(st.tuples(texts, texts), max_size=6),
    ),
    max_size=4,
)


def message(sec: int, nanosec: int, frame_id: str, report: list[Status]) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = sec, nanosec, frame_id
    msg.status = [
        DiagnosticStatus(
            level=bytes((s.level,)),
            name=s.name,
            message=s.message,
            hardware_id=s.hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in s.values],
        )
        for s in report
    ]
    return msg


@settings(max_examples=300, deadline=None)
@given(st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1), texts, statuses)
def test_the_bytes_are_the_standard_message(sec, nanosec, frame_id, report):
    """Deserialized, the bytes are what rclpy sends for the message it builds from the same
    values, and as long (rclpy leaves its padding bytes unset, so the bytes themselves may
    differ there; strings end at a NUL in both)."""
    data = serialized_array(sec, nanosec, report, frame_id)
    reference = serialize_message(message(sec, nanosec, frame_id, report))
    assert deserialize_message(data, DiagnosticArray) == deserialize_message(
        reference, DiagnosticArray
    )
    assert len(data) == len(reference)


def test_repeated_reports_with_changing_values_stay_exact():
    """The cached pieces (names, keys, key/value pairs at an offset) never leak from one
    report into another: counters that grow change every later offset."""
    for n in range(0, 2000, 37):
        report = [
            Status(OK, "/wam/node: timing", "", "wam", [("steps", str(n)), ("late", str(n // 3))]),
            Status(WARN, "/wam/node: input validation", f"{n} rejected", "wam", [("k", "v")]),
        ]
        data = serialized_array(n, 7 * n, report)
        assert deserialize_message(data, DiagnosticArray) == message(n, 7 * n, "", report)
