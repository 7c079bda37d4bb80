"""The reader registry: a format is a unit added without editing the others."""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
import pytest

from calib.errors import InputError
from calib.io import FileInfo, VcTable, load_file, readers
from calib.io.readers import Reader, choose_reader, get_reader, register, unregister


class KeyValueReader(Reader):
    """A toy format: lines 'k=<N/m> vc=<m/s>' in a file that starts with 'KV1'."""

    name = "kv-test"
    title = "key=value test format"

    def sniff(self, path, head):
        return 0.95 if head.startswith(b"KV1\n") else 0.0

    def read(self, path, data, *, columns=None):
        rows = [
            dict(p.split("=") for p in line.split())
            for line in data.decode().split("\n")[1:]
            if line
        ]
        k = np.array([float(r["k"]) for r in rows])
        vc = np.array([float(r["vc"]) for r in rows])
        info = FileInfo(
            path,
            "",
            "vc_table",
            len(rows),
            MappingProxyType({}),
            (),
            {},
            (),
            "",
            (),
            format=self.name,
        )
        return VcTable(info=info, k=k, Vc=vc, Vc_err=None, direction=np.full(len(rows), "up"))


@pytest.fixture
def kv_reader():
    reader = register(KeyValueReader())
    yield reader
    unregister(reader.name)


def test_builtin_readers():
    assert {"calib-csv", "delimited", "xlook"} <= set(readers.readers())


def test_a_registered_reader_reads_its_files_and_leaves_the_others(tmp_path, kv_reader):
    path = tmp_path / "a.kv"
    path.write_text("KV1\nk=700 vc=4e-7\nk=3500 vc=3.9e-7\n")
    d = load_file(path)
    assert d.info.format == "kv-test" and d.k.tolist() == [700.0, 3500.0]
    csv = tmp_path / "b.csv"
    csv.write_text("k [N/m], Vc [m/s]\n700, 4e-7\n")
    assert load_file(csv).info.format == "calib-csv"


def test_format_forces_a_reader(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("k [N/m]\tVc [m/s]\n700\t4e-7\n")
    assert load_file(path, format="delimited").info.format == "delimited"
    with pytest.raises(InputError, match=r"unknown format 'nope' \(formats: calib-csv"):
        load_file(path, format="nope")
    assert get_reader("xlook").name == "xlook"


def test_register_checks_its_argument(kv_reader):
    with pytest.raises(InputError, match="already registered"):
        register(KeyValueReader())
    with pytest.raises(InputError, match=r"expected a calib\.io\.readers\.Reader"):
        register(object())


def test_a_failing_sniffer_does_not_claim_files(tmp_path):
    class Broken(KeyValueReader):
        name = "broken-test"

        def sniff(self, path, head):
            raise RuntimeError("bug in a plugin")

    register(Broken())
    try:
        path = tmp_path / "b.csv"
        path.write_text("k [N/m], Vc [m/s]\n700, 4e-7\n")
        assert choose_reader(str(path), path.read_bytes()).name == "calib-csv"
    finally:
        unregister("broken-test")


def test_entry_point_readers_are_loaded(monkeypatch):
    class EntryPoint:
        name = "kv-ep"

        def load(self):
            class Plugin(KeyValueReader):
                name = "kv-ep"

            return Plugin

    import importlib.metadata

    monkeypatch.setattr(readers, "_ENTRY_POINTS_LOADED", False)
    monkeypatch.setattr(
        importlib.metadata,
        "entry_points",
        lambda group: [EntryPoint()] if group == "calib.readers" else [],
    )
    try:
        assert "kv-ep" in readers.readers()
    finally:
        unregister("kv-ep")
