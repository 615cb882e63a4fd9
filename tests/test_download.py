"""The OG-MARL downloader against a real HTTP server on 127.0.0.1 (Range, dropped connections, a server
that ignores Range, 404s, stalls), serving zips built here in the published layout."""

from __future__ import annotations

import hashlib
import io
import json
import os
import random
import re
import socket
import threading
import time
import urllib.request
import zipfile
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from recipe.data.download import (
    DATASETS,
    ChecksumError,
    DownloadError,
    OfflineError,
    UnsafeArchiveError,
    dataset_url,
    download,
    vault_path,
)
from recipe.data.vault import list_qualities

NAME = "omiga/mamujoco/2ant"
URL_PATH = "/prior_work/omiga/mamujoco/2ant.zip"
QUALITIES = ("Expert", "Medium", "Medium-Expert", "Medium-Replay")


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, *args):
        pass

    def _send(self, code: int, headers: dict, payload: bytes, send_bytes: int | None = None) -> None:
        self.send_response(code)
        for key, value in headers.items():
            self.send_header(key, str(value))
        self.end_headers()
        payload = payload if send_bytes is None else payload[:send_bytes]
        self.wfile.write(payload)
        self.wfile.flush()
        self.server.sent.append(len(payload))
        self.close_connection = True

    def do_GET(self):
        srv = self.server
        srv.requests.append((self.path, dict(self.headers)))
        mode = srv.modes.pop(0) if srv.modes else srv.mode
        if mode == "redirect":  # as Hugging Face's resolve/ URLs do, to a CDN
            return self._send(302, {"Location": f"/cdn{self.path}?signed=1", "Content-Length": 0}, b"")
        body = srv.files.get(self.path.removeprefix("/cdn").split("?")[0])
        if mode == "404" or body is None:
            return self._send(404, {"Content-Length": 9}, b"not found")
        if mode == "stall":
            time.sleep(1.0)
            return None
        etag = '"' + hashlib.md5(body).hexdigest() + '"'
        rng = self.headers.get("Range")
        if rng and mode != "ignore_range" and self.headers.get("If-Range") in (None, etag):
            start = int(rng.removeprefix("bytes=").split("-")[0])
            if start >= len(body):
                return self._send(416, {"Content-Range": f"bytes */{len(body)}", "Content-Length": 0}, b"")
            payload = body[start:]
            headers = {"Content-Range": f"bytes {start}-{len(body) - 1}/{len(body)}", "Content-Length": len(payload), "ETag": etag}
            return self._send(206, headers, payload)
        length = len(body) + (100 if mode == "lie" else 0)
        half = len(body) // 2 if mode == "drop" else None
        return self._send(200, {"Content-Length": length, "ETag": etag}, body, send_bytes=half)


@pytest.fixture
def server():
    srv = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
    srv.daemon_threads = True
    srv.files, srv.requests, srv.sent, srv.modes, srv.mode = {}, [], [], [], "normal"
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    srv.base = f"http://127.0.0.1:{srv.server_address[1]}"
    srv.stopped = False

    def stop():
        if not srv.stopped:
            srv.stopped = True
            srv.shutdown()
            srv.server_close()

    srv.stop = stop
    yield srv
    stop()


def vault_zip(scenario: str = "2ant", qualities=QUALITIES, extra: list[tuple[zipfile.ZipInfo | str, bytes]] = ()) -> bytes:
    """A zip in the published layout: <scenario>.vlt/<quality>/{metadata.json, manifest.ocdbt, d/<hash>}."""
    buffer, rng = io.BytesIO(), random.Random(0)
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as zf:
        for q in qualities:
            zf.writestr(f"{scenario}.vlt/{q}/metadata.json", json.dumps({"version": 1.2, "structure_shape": {}}))
            zf.writestr(f"{scenario}.vlt/{q}/manifest.ocdbt", rng.randbytes(512))
            zf.writestr(f"{scenario}.vlt/{q}/d/{q.lower()}0123456789abcdef", rng.randbytes(40_000))
        for info, data in extra:
            zf.writestr(info, data)
    return buffer.getvalue()


def leftovers(cache: Path) -> list[str]:
    """Files the downloader must not leave behind: parts, hidden extraction folders."""
    return sorted(str(p.relative_to(cache)) for p in cache.rglob("*") if p.name.endswith((".part", ".part.json")) or ".extract-" in p.name)


def test_full_download_unpacks_the_vault_and_checks_the_sha256(server, tmp_path, capsys):
    body = vault_zip()
    server.files[URL_PATH] = body
    cache = tmp_path / "cache"
    path = download(NAME, cache, base_url=server.base, sha256=hashlib.sha256(body).hexdigest().upper())
    assert path == cache / "omiga" / "mamujoco" / "2ant.vlt" == vault_path(NAME, cache)
    assert sorted(p.name for p in path.iterdir()) == sorted(QUALITIES)
    assert json.loads((path / "Expert" / "metadata.json").read_text())["version"] == 1.2
    assert (path / "Medium" / "d" / "medium0123456789abcdef").stat().st_size == 40_000
    record = json.loads((path.parent / "2ant.vlt.json").read_text())
    assert record["sha256"] == hashlib.sha256(body).hexdigest() and record["qualities"] == sorted(QUALITIES)
    assert not (path.parent / "2ant.zip").exists() and leftovers(cache) == []
    err = capsys.readouterr().err
    assert "qualities Expert, Medium, Medium-Expert, Medium-Replay arrived" in err
    assert len(server.requests) == 1 and "Range" not in server.requests[0][1]


def test_resume_after_a_dropped_connection_sends_range(server, tmp_path):
    body = vault_zip()
    server.files[URL_PATH] = body
    server.modes = ["drop"]
    cache = tmp_path / "cache"
    part = cache / "omiga" / "mamujoco" / "2ant.zip.part"
    with pytest.raises(DownloadError, match=r"stopped at \d+ of \d+ bytes .*kept: run again to resume"):
        download(NAME, cache, base_url=server.base, progress=False)
    half = len(body) // 2
    assert part.stat().st_size == half and not vault_path(NAME, cache).exists()
    path = download(NAME, cache, base_url=server.base, sha256=hashlib.sha256(body).hexdigest(), progress=False, keep_zip=True)
    (_, first), (_, second) = server.requests
    assert "Range" not in first and second["Range"] == f"bytes={half}-"
    assert second["If-Range"] == '"' + hashlib.md5(body).hexdigest() + '"'
    assert server.sent == [half, len(body) - half]
    assert (path.parent / "2ant.zip").read_bytes() == body and leftovers(cache) == []


def test_resume_follows_a_redirect_with_the_range(server, tmp_path):
    body = vault_zip()
    server.files[URL_PATH] = body
    server.modes = ["redirect", "drop", "redirect"]
    with pytest.raises(DownloadError, match="run again to resume"):
        download(NAME, tmp_path / "cache", base_url=server.base, progress=False)
    path = download(NAME, tmp_path / "cache", base_url=server.base, sha256=hashlib.sha256(body).hexdigest(), progress=False)
    assert [p for p, _ in server.requests] == [URL_PATH, f"/cdn{URL_PATH}?signed=1"] * 2
    assert server.requests[3][1]["Range"] == f"bytes={len(body) // 2}-" and server.sent[-1] == len(body) - len(body) // 2
    assert len(list_qualities(path)) == 4


def test_a_server_ignoring_range_restarts_cleanly(server, tmp_path):
    body = vault_zip()
    server.files[URL_PATH] = body
    server.mode = "ignore_range"
    part = tmp_path / "cache" / "omiga" / "mamujoco" / "2ant.zip.part"
    part.parent.mkdir(parents=True)
    part.write_bytes(b"garbage from some earlier attempt" * 100)  # would corrupt the zip if appended to
    path = download(NAME, tmp_path / "cache", base_url=server.base, sha256=hashlib.sha256(body).hexdigest(), progress=False)
    assert server.requests[0][1]["Range"] == f"bytes={len(b'garbage from some earlier attempt') * 100}-"
    assert server.sent == [len(body)] and len(list(path.iterdir())) == 4


def test_a_part_larger_than_the_file_restarts(server, tmp_path):
    body = vault_zip()
    server.files[URL_PATH] = body
    part = tmp_path / "cache" / "omiga" / "mamujoco" / "2ant.zip.part"
    part.parent.mkdir(parents=True)
    part.write_bytes(b"x" * (len(body) + 10))  # the server answers 416
    path = download(NAME, tmp_path / "cache", base_url=server.base, sha256=hashlib.sha256(body).hexdigest(), progress=False)
    assert [r[1].get("Range") for r in server.requests] == [f"bytes={len(body) + 10}-", None] and path.is_dir()


def test_a_wrong_sha256_is_refused_and_not_kept(server, tmp_path):
    server.files[URL_PATH] = vault_zip()
    cache = tmp_path / "cache"
    with pytest.raises(ChecksumError, match="sha256 .* expected 0{64}"):
        download(NAME, cache, base_url=server.base, sha256="0" * 64, progress=False)
    env_dir = cache / "omiga" / "mamujoco"
    assert not (env_dir / "2ant.zip").exists() and not (env_dir / "2ant.vlt").exists() and leftovers(cache) == []


def test_a_size_mismatch_is_refused(server, tmp_path):
    body = vault_zip()
    server.files[URL_PATH] = body
    server.mode = "lie"  # Content-Length 100 bytes more than it sends
    cache = tmp_path / "cache"
    with pytest.raises(DownloadError, match=rf"stopped at {len(body)} of {len(body) + 100} bytes \(Content-Length\)"):
        download(NAME, cache, base_url=server.base, progress=False)
    env_dir = cache / "omiga" / "mamujoco"
    assert not (env_dir / "2ant.zip").exists() and not (env_dir / "2ant.vlt").exists()


def _symlink(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name)
    info.external_attr = 0o120777 << 16
    return info


@pytest.mark.parametrize("entry", ["../evil", "2ant.vlt/Expert/../../../evil", "ABSOLUTE", "SYMLINK"])
def test_a_zip_slip_archive_is_refused(server, tmp_path, entry):
    cache = tmp_path / "cache"
    if entry == "ABSOLUTE":
        entry = str(tmp_path / "evil")
    info = _symlink("2ant.vlt/Expert/link") if entry == "SYMLINK" else zipfile.ZipInfo(entry)
    server.files[URL_PATH] = vault_zip(extra=[(info, b"/etc/passwd" if entry == "SYMLINK" else b"pwned")])
    with pytest.raises(UnsafeArchiveError, match="refusing archive entry " + re.escape(repr(info.filename))):
        download(NAME, cache, base_url=server.base, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]  # nothing outside the cache
    assert not vault_path(NAME, cache).exists() and not (cache / "omiga" / "evil").exists()
    assert not any(".extract-" in p.name for p in cache.rglob("*"))


def test_a_damaged_archive_leaves_no_half_extracted_vault(server, tmp_path):
    body = bytearray(vault_zip())
    body[body.index(b"manifest.ocdbt") + 200] ^= 0xFF  # a byte of the first manifest's data: a CRC error mid-way
    server.files[URL_PATH] = bytes(body)
    cache = tmp_path / "cache"
    with pytest.raises(DownloadError, match="unpacking .* failed .*nothing was installed"):
        download(NAME, cache, base_url=server.base, progress=False)
    assert not vault_path(NAME, cache).exists() and leftovers(cache) == []


def test_an_archive_without_the_vault_folder_is_refused(server, tmp_path):
    server.files[URL_PATH] = vault_zip(scenario="3hopper")
    with pytest.raises(DownloadError, match=r"no '2ant\.vlt/' folder \(its top level: 3hopper\.vlt/\)"):
        download(NAME, tmp_path / "cache", base_url=server.base, progress=False)


def test_missing_qualities_are_reported_and_then_cached(server, tmp_path, capsys):
    server.files[URL_PATH] = vault_zip(qualities=("Expert",))
    path = download(NAME, tmp_path / "cache", base_url=server.base)
    assert "qualities Expert arrived; missing Medium, Medium-Expert, Medium-Replay" in capsys.readouterr().err
    server.stop()
    assert download(NAME, tmp_path / "cache", base_url=server.base, progress=False) == path  # the record says what arrived


def test_a_second_call_uses_the_cache_without_network(server, tmp_path, monkeypatch):
    server.files[URL_PATH] = vault_zip()
    path = download(NAME, tmp_path / "cache", base_url=server.base, progress=False)
    server.stop()

    def no_network(*args, **kwargs):
        raise AssertionError("network used")

    monkeypatch.setattr(urllib.request, "urlopen", no_network)
    assert download(NAME, tmp_path / "cache", base_url=server.base, progress=False) == path
    assert download(NAME, tmp_path / "cache", progress=False) == path  # whatever the base


def test_a_zip_placed_by_hand_is_unpacked_offline(tmp_path, monkeypatch):
    monkeypatch.setattr(urllib.request, "urlopen", lambda *a, **k: (_ for _ in ()).throw(AssertionError("network used")))
    body = vault_zip()
    zip_path = tmp_path / "cache" / "omiga" / "mamujoco" / "2ant.zip"
    zip_path.parent.mkdir(parents=True)
    zip_path.write_bytes(body)
    with pytest.raises(ChecksumError, match="moved it to .*2ant.zip.bad"):
        download(NAME, tmp_path / "cache", sha256="f" * 64, progress=False)
    os.replace(zip_path.with_name("2ant.zip.bad"), zip_path)
    path = download(NAME, tmp_path / "cache", sha256=hashlib.sha256(body).hexdigest(), progress=False)
    assert len(list_qualities(path)) == 4 and not zip_path.exists()


def test_a_404_names_the_url(server, tmp_path):
    server.mode = "404"
    with pytest.raises(DownloadError, match=rf"{server.base}{URL_PATH} answered 404 Not Found"):
        download(NAME, tmp_path / "cache", base_url=server.base, progress=False)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_refused_connection_says_offline_and_keeps_the_part(tmp_path):
    base = f"http://127.0.0.1:{_closed_port()}"
    part = tmp_path / "cache" / "omiga" / "mamujoco" / "2ant.zip.part"
    part.parent.mkdir(parents=True)
    part.write_bytes(b"z" * 1234)
    with pytest.raises(OfflineError, match="ConnectionRefusedError") as info:
        download(NAME, tmp_path / "cache", base_url=base, progress=False)
    message = str(info.value)
    assert f"cannot reach {base}{URL_PATH}" in message and "seems to be offline" in message
    assert f"place the zip at {part.with_suffix('')}" in message and "1234 bytes already in" in message
    assert part.read_bytes() == b"z" * 1234


def test_a_dns_failure_says_offline(tmp_path, monkeypatch):
    def no_dns(*args, **kwargs):
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    monkeypatch.setattr(socket, "getaddrinfo", no_dns)
    with pytest.raises(OfflineError, match=r"gaierror.*seems to be offline"):
        download(NAME, tmp_path / "cache", base_url="http://og-marl.invalid", progress=False)


def test_a_stalled_server_times_out(server, tmp_path):
    server.files[URL_PATH] = vault_zip()
    server.mode = "stall"
    with pytest.raises(OfflineError, match="timed out.*seems to be offline"):
        download(NAME, tmp_path / "cache", base_url=server.base, progress=False, timeout=0.3)


def test_an_unknown_name_gets_a_did_you_mean():
    with pytest.raises(ValueError, match=r"unknown OG-MARL dataset 'omiga/mamujoco/2antt'\. Did you mean 'omiga/mamujoco/2ant'"):
        dataset_url("omiga/mamujoco/2antt")
    with pytest.raises(ValueError, match=r"Did you mean .*'og_marl/smac_v1/5m_vs_6m'.*known: alberdice/rware/small-2ag"):
        download("5m_vs_6n", "unused")


def test_the_table_and_urls(monkeypatch):
    base = "https://huggingface.co/datasets/InstaDeepAI/og-marl/resolve/main"
    assert dataset_url("og_marl/smac_v1/3m") == f"{base}/core/smac_v1/3m.zip"
    assert dataset_url("og_marl/gymnasium_mamujoco/6halfcheetah") == f"{base}/core/gymnasium_mamujoco/6halfcheetah.zip"
    assert dataset_url("omar/mpe/simple_spread") == f"{base}/prior_work/omar/mpe/simple_spread.zip"
    assert dataset_url("omiga/mamujoco/3hopper", base_url="http://mirror/x/") == "http://mirror/x/prior_work/omiga/mamujoco/3hopper.zip"
    monkeypatch.setenv("RECIPE_OGMARL_BASE_URL", "http://127.0.0.1:9")
    assert dataset_url("cfcql/smac_v1/2s3z") == "http://127.0.0.1:9/prior_work/cfcql/smac_v1/2s3z.zip"
    core = {n for n in DATASETS if n.startswith("og_marl/")}
    assert len(core) == 16 and {"og_marl/smac_v2/terran_10_vs_10", "og_marl/mamujoco/2ant"} <= core
    assert DATASETS["omiga/mamujoco/2ant"].qualities == QUALITIES and DATASETS["omiga/mamujoco/2ant"].size_gb == 1.31
    assert DATASETS["omar/mpe/simple_tag"].qualities == ("Expert", "Medium", "Medium-Replay", "Random")
    assert DATASETS["og_marl/smac_v1/8m"].qualities == ("Good", "Medium", "Poor") and DATASETS["og_marl/smac_v1/8m"].size_gb == 2.53


def test_the_command_line_lists_the_datasets(capsys):
    from recipe.cli import main

    assert main(["data", "list"]) == 0
    out = capsys.readouterr().out
    assert "omar/mpe/simple_spread" in out and "4.98 GB" in out and "Medium-Replay" in out


def test_recipe_data_download_command_on_loopback(server, tmp_path):
    """The user's command, `recipe data download omiga/mamujoco/2ant`, end to end against loopback."""
    import os
    import subprocess

    from tests.test_train import _recipe

    server.files[URL_PATH] = vault_zip()
    env = {**os.environ, "RECIPE_OGMARL_BASE_URL": server.base, "RECIPE_DATA_DIR": str(tmp_path / "data")}
    proc = subprocess.run([*_recipe(), "data", "download", NAME], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    path = Path(proc.stdout.strip().splitlines()[-1])
    assert path == tmp_path / "data" / "og-marl" / "omiga" / "mamujoco" / "2ant.vlt" and (path / "Expert" / "metadata.json").is_file()
    server.stop()
    offline = subprocess.run(
        [*_recipe(), "data", "download", "omiga/mamujoco/3hopper"], capture_output=True, text=True, timeout=120, env=env
    )
    assert offline.returncode == 2 and "offline" in offline.stderr
