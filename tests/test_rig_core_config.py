"""The rig's TOML writer for the core's configuration reads back as the same data (tomllib)."""

from __future__ import annotations

import tomllib

from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core_config import to_toml

keys = st.text(st.sampled_from("abcdefghijklmnopqrstuvwxyz_0123456789"), min_size=1, max_size=8) | st.text(
    max_size=6)
scalars = (st.booleans() | st.integers(-2**63, 2**63 - 1) | st.text(max_size=20)
           | st.floats(allow_nan=False, allow_infinity=False))
values = scalars | st.lists(st.integers(-1000, 1000) | st.text(max_size=5), max_size=4)
tables = st.recursive(st.dictionaries(keys, values, max_size=5),
                      lambda inner: st.dictionaries(keys, values | inner, max_size=4), max_leaves=12)


@settings(max_examples=200, deadline=None)
@given(tables)
def test_to_toml_reads_back_as_the_same_data(data: dict) -> None:
    assert tomllib.loads(to_toml(data)) == data
