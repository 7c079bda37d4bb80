"""xlook binary files: both slot layouts, the unit rules, mappings with a scale, and the
errors of truncated, oversized and damaged files.

No public xlook file may be shipped, so the files are built here byte by byte from the
format description (big-endian: 20-byte title, int32 nrec, nchan, swp, float32 dtime,
16 or 32 channel headers of 84 bytes, then float32 data channel by channel), with
``struct`` and without calib's reader code.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from calib.errors import DataError
from calib.io import FrictionRecord, load_file
from calib.io.readers import choose_reader


def xlook_bytes(
    channels, *, slots=32, title="p5000", nrec=None, nchan=None, swp=1, dtime=0.01, nelem=None
):
    """An xlook file: ``channels`` are (name, units, values[, gain, comment]); names and
    units are Latin-1; ``nelem`` overrides the header's nelem of each channel."""
    n = max(len(c[2]) for c in channels)
    out = bytearray(title.encode("ascii").ljust(20, b"\0"))
    out += struct.pack(">i", n if nrec is None else nrec)
    out += struct.pack(">i", len(channels) if nchan is None else nchan)
    out += struct.pack(">i", swp)
    out += struct.pack(">f", dtime)
    for s in range(slots):
        if s < len(channels):
            name, units, values = channels[s][:3]
            gain = channels[s][3] if len(channels[s]) > 3 else 1.0
            comment = channels[s][4] if len(channels[s]) > 4 else "a channel"
            count = len(values) if nelem is None else nelem[s]
        else:
            name, units, gain, comment, count = "no_val", "", 0.0, "", 0
        out += name.encode("latin-1").ljust(13, b"\0")
        out += units.encode("latin-1").ljust(13, b"\0")
        out += struct.pack(">f", gain)
        out += comment.encode("latin-1").ljust(50, b"\0")
        out += struct.pack(">i", count)
    assert len(out) == 36 + 84 * slots
    for c in channels:
        out += struct.pack(f">{len(c[2])}f", *c[2])
    return bytes(out)


T = np.arange(300) * 0.1  # s
DISP = np.where(T < 15, 1.0 * T, 15 + 10 * (T - 15))  # um: a step from 1 to 10 um/s
MU = 0.6 + 0.01 * np.tanh(T - 15)
SHEAR = MU * 20.0  # MPa
NORMAL = np.full(T.size, 20.0)


def _write(tmp_path, data: bytes, name="p5000xlook"):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _f32(x):
    return np.asarray(x, dtype=np.float32).astype(np.float64)


@pytest.mark.parametrize("slots", [16, 32])
def test_both_layouts_read_the_channels_in_si(tmp_path, slots):
    channels = [
        ("Time", "sec", T),
        ("lp_disp", "mic", DISP),
        ("Shr_stress", "MPa", SHEAR),
        ("nor_stress", "MPa", NORMAL),
        ("mu", ".", MU),
        ("ec_disp", "mic", DISP * 0.9),
    ]
    path = _write(tmp_path, xlook_bytes(channels, slots=slots))
    assert choose_reader(str(path), path.read_bytes()[:65536]).name == "xlook"
    d = load_file(path)
    assert isinstance(d, FrictionRecord) and d.info.format == f"xlook ({slots} slots)"
    assert d.n_rows == T.size
    np.testing.assert_array_equal(d.t, _f32(T))
    np.testing.assert_array_equal(d.load_point_displacement, _f32(DISP) * 1e-6)
    np.testing.assert_array_equal(d.mu, _f32(MU))
    np.testing.assert_array_equal(d.shear_stress, _f32(SHEAR) * 1e6)
    np.testing.assert_array_equal(d.normal_stress, _f32(NORMAL) * 1e6)
    assert d.header_value("title") == "p5000"
    assert d.sources["load_point_displacement"].column == "lp_disp"
    assert d.sources["load_point_displacement"].position == 2
    assert any("channel 6 'ec_disp'" in w and "ignored" in w for w in d.warnings)
    # the load-point velocity is derived from the displacement: 1 then 10 um/s
    np.testing.assert_allclose(d.load_point_velocity[T < 14.5], 1e-6, rtol=1e-5)
    np.testing.assert_allclose(d.load_point_velocity[T > 15.5], 1e-5, rtol=1e-5)


def test_raw_channels_need_a_scale_and_say_so(tmp_path):
    counts = DISP * 400.0  # 1 count = 2.5 nm
    channels = [("time", "s", T), ("lp_disp", "bits", counts), ("mu", "", MU)]
    path = _write(tmp_path, xlook_bytes(channels))
    with pytest.raises(DataError) as exc:
        load_file(path)
    (problem,) = exc.value.problems
    assert "channel 2 'lp_disp' is in 'bits'" in problem
    assert "channels in um, MPa, s or a dimensionless mu map directly" in problem
    assert "--columns 'disp=lp_disp[" in problem
    d = load_file(path, columns="disp=lp_disp[2.5 nm]")
    np.testing.assert_allclose(d.load_point_displacement, _f32(counts) * 2.5e-9, rtol=1e-15)
    assert d.sources["load_point_displacement"].how == "mapped"


def test_channels_by_position_and_unknown_names(tmp_path):
    channels = [("sample_time", "s", T), ("ch1", "um", DISP), ("ch2", "-", MU)]
    path = _write(tmp_path, xlook_bytes(channels, slots=16))
    d = load_file(path, columns="t=#1,disp=#2,mu=#3")
    np.testing.assert_array_equal(d.mu, _f32(MU))
    with pytest.raises(DataError, match="missing the time column"):
        load_file(path, columns="disp=#2,mu=#3")


def test_truncated_file(tmp_path):
    data = xlook_bytes([("Time", "sec", T), ("lp_disp", "mic", DISP), ("mu", ".", MU)])
    path = _write(tmp_path, data[:-10])
    assert choose_reader(str(path), path.read_bytes()[:65536]).name == "xlook"
    with pytest.raises(
        DataError,
        match=r"32-slot layout: 3 channels of 300 values each, 900 values in all, "
        r"need 6324 bytes; the file is 10 bytes short: a truncated file\?",
    ):
        load_file(path)


def test_extra_bytes(tmp_path):
    data = xlook_bytes([("Time", "sec", T), ("lp_disp", "mic", DISP), ("mu", ".", MU)], slots=16)
    path = _write(tmp_path, data + b"\0\0\0\0")
    with pytest.raises(DataError, match=r"16-slot layout.* with 4 bytes too many"):
        load_file(path)


def test_wrong_sizes_and_damaged_values(tmp_path):
    # channels of different lengths
    data = xlook_bytes([("Time", "sec", T), ("lp_disp", "mic", DISP[:-5]), ("mu", ".", MU)])
    with pytest.raises(DataError, match="different numbers of records"):
        load_file(_write(tmp_path, data, "a"))
    # a NaN in the data, named by channel and record
    bad = DISP.copy()
    bad[41] = np.nan
    data = xlook_bytes([("Time", "sec", T), ("lp_disp", "mic", bad), ("mu", ".", MU)])
    with pytest.raises(DataError, match=r"channel 2 'lp_disp', record 42: not a finite number"):
        load_file(_write(tmp_path, data, "b"))
    # a repeated time stamp: that record is left out, with a warning naming it
    t = T.copy()
    t[100] = t[99]
    data = xlook_bytes([("Time", "sec", t), ("lp_disp", "mic", DISP), ("mu", ".", MU)])
    d = load_file(_write(tmp_path, data, "c"))
    assert d.n_rows == T.size - 1
    assert any("1 row(s) left out, a time stamp repeated: record(s) 101" in w for w in d.warnings)
    np.testing.assert_array_equal(d.t, np.delete(_f32(t), 100))
    # the header disagrees with the slots in use: accepted, with a warning
    data = xlook_bytes([("Time", "sec", T), ("lp_disp", "mic", DISP), ("mu", ".", MU)], nchan=4)
    d = load_file(_write(tmp_path, data, "d"))
    assert any("says 4 channels in use" in w for w in d.warnings)


def test_binary_that_is_not_xlook_is_not_claimed(tmp_path):
    path = _write(tmp_path, bytes(range(256)) * 20, "junk.bin")
    assert choose_reader(str(path), path.read_bytes()).name == "calib-csv"
    with pytest.raises(DataError, match="binary"):
        load_file(path)


def test_latin1_names_and_units_are_read(tmp_path):
    # one non-ASCII byte (Latin-1 'µ' = 0xb5) in a unit and one in a name
    channels = [("Time", "sec", T), ("lp_disp", "\xb5m", DISP), ("mu_\xe9", ".", MU)]
    data = xlook_bytes(channels)
    assert b"\xb5m\0" in data
    path = _write(tmp_path, data)
    assert choose_reader(str(path), data[:65536]).name == "xlook"
    d = load_file(path, columns="mu=#3")
    np.testing.assert_array_equal(d.load_point_displacement, _f32(DISP) * 1e-6)
    assert d.sources["load_point_displacement"].unit == "\u00b5m"
    assert d.info.column_names[2] == "mu_\u00e9"


def test_a_short_32_slot_file_is_a_truncated_32_slot_file(tmp_path):
    channels = [("Time", "sec", T), ("lp_disp", "mic", DISP), ("mu", ".", MU)]
    data = xlook_bytes(channels, slots=32)
    # 1,000 bytes short: the 16-slot reading would have 344 bytes to spare
    path = _write(tmp_path, data[:-1000])
    with pytest.raises(DataError) as exc:
        load_file(path)
    (problem,) = exc.value.problems
    assert "32-slot layout" in problem and "1000 bytes short: a truncated file?" in problem
    assert "16-slot" not in problem and "too many" not in problem
    need = 36 + 84 * 32 + 4 * 3 * T.size
    assert f"need {need} bytes" in problem and "3 channels of 300 values each" in problem


def test_a_negative_nelem_names_its_channel(tmp_path):
    channels = [("Time", "sec", T), ("lp_disp", "mic", DISP), ("mu", ".", MU)]
    data = xlook_bytes(channels, slots=16, nelem=[300, -7, 300])
    with pytest.raises(DataError) as exc:
        load_file(_write(tmp_path, data))
    assert exc.value.problems == [
        "channel 2 'lp_disp' (slot 2 of 16): nelem = -7 < 0: the channel header is damaged"
    ]


def test_a_complete_mapping_reads_no_other_channel(tmp_path):
    # the normal stress channel is 0 throughout: unusable, and not needed beside mu;
    # never read when the mapping names t, disp and mu
    channels = [("Time", "sec", T), ("lp_disp", "mic", DISP), ("mu", ".", MU)]
    channels.append(("nor_stress", "MPa", np.zeros(T.size)))
    path = _write(tmp_path, xlook_bytes(channels))
    d = load_file(path)
    assert d.normal_stress is None and d.n_rows == T.size
    assert "normal_stress" not in d.sources
    assert any(
        "channel 4 'nor_stress': normal stress <= 0" in w and "on every row (300); not used" in w
        for w in d.warnings
    )
    # without mu, the normal stress is needed (mu = shear / normal): refused, naming the fix
    shear = [("Time", "sec", T), ("lp_disp", "mic", DISP), ("Shr_stress", "MPa", SHEAR)]
    bad = _write(tmp_path, xlook_bytes([*shear, channels[3]]), "shear")
    with pytest.raises(DataError, match=r"normal stress <= 0.*on every row \(300\); reduce"):
        load_file(bad)
    d = load_file(path, columns="t=Time,disp=lp_disp,mu=mu")
    assert d.normal_stress is None and d.n_rows == T.size
    assert any("channel 4 'nor_stress' [MPa] not read" in w for w in d.warnings)
