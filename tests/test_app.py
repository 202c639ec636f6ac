"""`lipgl app`: the jobs called directly, the server's sockets, and the page in a real browser.

- The jobs (lipgl.app.jobs): errors are one-line page messages, never tracebacks;
  a session runs one job at a time; its folder goes when the session ends.
- The server: started as `lipgl app --port FREE`, it listens on 127.0.0.1 only and
  holds no connection off the machine (read from /proc/net/tcp*), and removes its
  folder when stopped.
- The page: headless Chromium driven by Selenium types a sentence, presses Speak,
  waits for the video and fetches it (H.264 + AAC, as long as the speech); a bad
  cue file shows lipgl's error in the page; every request the page makes stays on
  127.0.0.1; a screenshot is kept in the test's temp folder.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
import wave
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import pytest

from lipgl.app.jobs import (
    FACE_CLIP,
    FACE_PHOTOS,
    MAX_TEXT,
    AppError,
    Sessions,
    dub_job,
    face_choices,
    make_face,
    message_of,
    speak_job,
)
from lipgl.cli import app as cli_app
from lipgl.demo import grid_face_dir
from lipgl.speech.phones import SpeechError
from lipgl.video import probe

HAVE_GRADIO = importlib.util.find_spec("gradio") is not None
HAVE_SELENIUM = importlib.util.find_spec("selenium") is not None
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
ESPEAK = shutil.which("espeak-ng")

needs_gradio = pytest.mark.skipif(not HAVE_GRADIO, reason="needs lipgl[app] (gradio)")
needs_browser = pytest.mark.skipif(
    not (HAVE_GRADIO and HAVE_SELENIUM and CHROMIUM and CHROMEDRIVER and ESPEAK),
    reason="the browser tests need gradio and selenium (lipgl[app,test]), Debian's chromium "
    "and chromium-driver, and espeak-ng: sh tools/bootstrap.sh test installs them",
)


# --- the jobs, called directly -------------------------------------------------


def _cue_file(path: Path) -> Path:
    """A plain 'start end label' TSV in face A's labels: closed, open, round, closed."""
    path.write_text("0.00\t0.20\tN\n0.20\t0.50\tA\n0.50\t0.80\tO\n0.80\t1.00\tN\n")
    return path


@pytest.fixture
def sessions(tmp_path: Path) -> Iterator[Sessions]:
    s = Sessions(tmp_path / "root")
    yield s
    s.close()


def test_speak_job_from_cues_writes_mp4_and_cues(sessions: Sessions, tmp_path: Path) -> None:
    with sessions.job("s1") as space:
        face = make_face(space, "drawn face A")
        seen: list[float] = []
        video, cues = speak_job(
            space, face, cues=_cue_file(tmp_path / "cues.tsv"), progress=lambda f, _: seen.append(f)
        )
    assert video.parent == space.folder and cues.parent == space.folder
    info = probe(video)
    assert info["codec"] == "h264" and (info["width"], info["height"]) == (512, 512)
    assert info["frames"] == 25  # 1.0 s at 25 fps
    assert cues.read_text().strip()  # Rhubarb TSV of the same motion
    assert seen == sorted(seen) and seen[-1] == 1.0  # progress only goes forward


def test_a_second_job_in_one_session_is_refused_while_others_run(sessions: Sessions) -> None:
    with sessions.job("s1"):
        with pytest.raises(AppError, match="already running"):
            with sessions.job("s1"):
                pass
        with sessions.job("s2"):  # another page is another session
            pass
    with sessions.job("s1"):  # free again once the first finished
        pass


def test_session_folders_go_when_the_session_ends_and_at_close(tmp_path: Path) -> None:
    sessions = Sessions(tmp_path / "root")
    a, b = sessions.get("a").folder, sessions.get("b").folder
    (a / "out.mp4").write_bytes(b"x")
    assert a.parent == b.parent == tmp_path / "root"
    sessions.end("a")
    assert not a.exists() and b.is_dir() and len(sessions) == 1
    sessions.end("a")  # twice is harmless
    sessions.close()
    assert not (tmp_path / "root").exists()


def test_bad_inputs_are_page_messages_naming_what_to_fix(
    sessions: Sessions, tmp_path: Path
) -> None:
    space = sessions.get("s")
    face = make_face(space, face_choices()[0])
    assert face.folder == grid_face_dir() and "CC BY 4.0" in face.credit
    cases = [
        (lambda: speak_job(space, face), "say what"),
        (lambda: speak_job(space, face, text="hi", cues=tmp_path / "x.tsv"), "not both"),
        (lambda: speak_job(space, face, text="a" * (MAX_TEXT + 1)), f"at most {MAX_TEXT}"),
        (lambda: speak_job(space, face, transcript="hello"), "upload the audio"),
        (lambda: make_face(space, "nobody"), "choose one of"),
        (lambda: make_face(space, FACE_PHOTOS, photos=[]), "at least two photos"),
        (lambda: make_face(space, FACE_CLIP), "upload the clip"),
        (lambda: dub_job(space, face, None, text="hi"), "upload the footage"),
    ]
    for call, words in cases:
        with pytest.raises(AppError, match=re.escape(words)):
            call()
    one, two = tmp_path / "a.png", tmp_path / "b.png"
    one.write_bytes(b"not an image")
    two.write_bytes(b"not an image")
    with pytest.raises(AppError, match="3 labels .* for 2 photos"):
        make_face(space, FACE_PHOTOS, photos=[one, two], labels="A,I,U")
    with pytest.raises(AppError, match="its own label"):
        make_face(space, FACE_PHOTOS, photos=[one, two], labels="A,A")


def test_a_broken_cue_file_is_lipgls_message_with_its_name(
    sessions: Sessions, tmp_path: Path
) -> None:
    bad = tmp_path / "broken_cues.tsv"
    bad.write_text("this is not\na cue file\n")
    space = sessions.get("s")
    with pytest.raises(SpeechError) as caught:
        speak_job(space, make_face(space, "drawn face A"), cues=bad)
    message = message_of(caught.value)
    assert "broken_cues.tsv" in message and "Traceback" not in message
    assert not list(space.folder.glob("*.mp4"))  # nothing half-made is offered


def test_dub_with_a_drawn_face_says_which_faces_can(sessions: Sessions, tmp_path: Path) -> None:
    footage = tmp_path / "footage.mp4"
    speak_job(
        sessions.get("x"),
        make_face(sessions.get("x"), "drawn face A"),
        cues=_cue_file(tmp_path / "c.tsv"),
    )[0].rename(footage)
    space = sessions.get("s")
    with pytest.raises(AppError, match="cannot dub footage.*real face"):
        dub_job(space, make_face(space, "drawn face B"), footage, text="hi")


def _grid() -> Path:
    env = os.environ.get("LIPGL_DATA")
    return (Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data") / "grid"


@pytest.mark.realdata
@pytest.mark.skipif(not (_grid() / "pwij3p.mpg").is_file(), reason="no GRID clips (LIPGL_DATA)")
@pytest.mark.skipif(
    not (importlib.util.find_spec("mediapipe") and importlib.util.find_spec("pocketsphinx")),
    reason="needs lipgl[track,speech]",
)
@pytest.mark.skipif(not ESPEAK, reason="espeak-ng missing")
def test_a_face_from_a_clip_then_a_dub_of_another_clip(sessions: Sessions) -> None:
    """The page's clip journey: bases and visemes from one clip, then the dub of another."""
    space = sessions.get("s")
    seen: list[float] = []
    face = make_face(
        space,
        FACE_CLIP,
        clip=_grid() / "id2_vcd_swwp2s.mpg",
        words="set white with p two soon",
        progress=lambda f, _: seen.append(f),
    )
    assert face.folder.parent == space.folder and (face.folder / "visemes.json").is_file()
    again = make_face(
        space, FACE_CLIP, clip=_grid() / "id2_vcd_swwp2s.mpg", words="set white with p two soon"
    )
    assert again == face  # built once per session and inputs
    assert seen == sorted(seen)
    dubbing: list[float] = []
    video = dub_job(
        space,
        face,
        _grid() / "pwij3p.mpg",
        text="hello there",
        progress=lambda f, _: dubbing.append(f),
    )
    info = probe(video)
    assert info["codec"] == "h264" and info["audio_codec"] == "aac"
    assert (info["width"], info["height"]) == (360, 288)
    assert dubbing == sorted(dubbing) and dubbing[-1] == 1.0


def test_unexpected_errors_are_one_line_and_logged(capsys: pytest.CaptureFixture) -> None:
    try:
        raise KeyError("frame")
    except KeyError as error:
        message = message_of(error)
    assert message.startswith("lipgl failed (KeyError") and "\n" not in message
    assert "Traceback" in capsys.readouterr().err  # the server's log has it


def test_refusals_name_no_python_keyword_the_page_has_no_control_for(monkeypatch) -> None:
    # the page has no --force or --allow-blink: the message tells the fix only
    from lipgl.drive import likeness as identity
    from lipgl.errors import InputError, LandmarkError
    from lipgl.realface.bases import _refuse_blinks

    with pytest.raises(LandmarkError) as shut:
        _refuse_blinks({"photo 'U' (u.jpg)": 0.05}, None, "", "choose another photo", False)
    base = SimpleNamespace(images=None, points=None)
    monkeypatch.setattr(identity, "face_likeness", lambda *args: 0.3)  # another person
    with pytest.raises(InputError) as other:
        identity.check_same_person(base, [0], [0], "the footage", "fix it")
    for error, fix in ((shut.value, "choose another photo"), (other.value, "fix it")):
        assert "=True" in str(error)  # the library's own words name the parameter
        message = message_of(error)
        assert "=True" not in message and message.endswith(fix), message


def test_error_box_names_uploads_by_file_name(tmp_path: Path) -> None:
    from lipgl.app.page import _error_html

    root = tmp_path / "root"
    error = SpeechError(f"cue file {root}/gradio/0a1b2c/my cues.tsv, line 1: <bad> & odd")
    box = _error_html(error, root)
    assert "my cues.tsv, line 1: &lt;bad&gt; &amp; odd" in box  # escaped, not markup
    assert str(root) not in box and 'class="lipgl-error"' in box
    assert _error_html(None, root) == ""


def test_upload_size_limit(sessions: Sessions, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr("lipgl.app.jobs.MAX_UPLOAD_MB", 0)
    space = sessions.get("s")
    with pytest.raises(AppError, match="larger than 0 MB"):
        speak_job(space, make_face(space, "drawn face A"), cues=_cue_file(tmp_path / "c.tsv"))


def test_loopback_addresses_and_the_note_for_others(monkeypatch, capsys) -> None:
    assert cli_app._loopback("127.0.0.1") and cli_app._loopback("::1")
    assert cli_app._loopback("localhost") and cli_app._loopback("127.0.0.2")
    assert not cli_app._loopback("0.0.0.0") and not cli_app._loopback("192.0.2.1")
    served = []
    monkeypatch.setattr(cli_app, "serve", lambda host, port, on_ready: served.append(host))
    monkeypatch.setattr(cli_app.importlib.util, "find_spec", lambda name: object())
    for host in ("127.0.0.1", "0.0.0.0"):
        cli_app.cmd_app(argparse.Namespace(host=host, port=7860, quiet=False))
    out = capsys.readouterr().out
    assert served == ["127.0.0.1", "0.0.0.0"]
    assert out.count("reachable by others") == 1 and "--host 0.0.0.0" in out
    with pytest.raises(argparse.ArgumentTypeError):
        cli_app.port_value("70000")


@needs_gradio
def test_page_has_its_ids_and_each_handler_gets_its_session(tmp_path: Path) -> None:
    """gradio passes gr.Request only to a handler whose annotation it can read as the class."""
    import warnings

    from lipgl.app.page import ELEMENT_IDS, build_page

    sessions = Sessions(tmp_path / "root")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            page = build_page(sessions)
        wrong = [str(w.message) for w in caught if "arguments for function" in str(w.message)]
        assert not wrong, wrong
        ids = {block.elem_id for block in page.blocks.values() if block.elem_id}
        assert set(ELEMENT_IDS) <= ids, set(ELEMENT_IDS) - ids
        assert {"face", "text", "audio", "speak", "video", "error"} <= ids
    finally:
        sessions.close()


# --- the server ----------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _App:
    """``lipgl app --port PORT`` in a child process, read until it serves."""

    def __init__(self, port: int) -> None:
        self.port = port
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "lipgl.cli", "app", "--port", str(port)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self.lines: list[str] = []
        self.url = self.folder = None
        reader = threading.Thread(target=self._read, daemon=True)
        reader.start()
        deadline = time.monotonic() + 120  # a loaded CI machine; start-up is measured apart
        while self.folder is None and time.monotonic() < deadline:
            if self.process.poll() is not None:
                break
            time.sleep(0.1)
        if self.folder is None:
            self.stop()
            raise AssertionError("lipgl app did not serve:\n" + "".join(self.lines))

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line)
            if m := re.search(r"serving (http://\S+)", line):
                self.url = m.group(1)
            if m := re.search(r"files in (\S+),", line):
                self.folder = Path(m.group(1))

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode


def _pids(root: int) -> set[int]:
    """The process and all its descendants, from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [root]
    while todo:
        pid = todo.pop()
        found.add(pid)
        todo.extend(children.get(pid, []))
    return found


def _address(text: str, family: int) -> str:
    """'host:port' of a /proc/net/tcp address (each 32-bit word in little-endian order)."""
    raw, port = text.split(":")
    data = bytes.fromhex(raw)
    packed = b"".join(data[i : i + 4][::-1] for i in range(0, len(data), 4))
    return f"{socket.inet_ntop(family, packed)}:{int(port, 16)}"


def _sockets(pids: set[int]) -> list[tuple[str, str, str]]:
    """(state, local, remote) of every TCP socket the processes hold; state '0A' is LISTEN."""
    inodes = set()
    for pid in pids:
        for fd in Path(f"/proc/{pid}/fd").glob("*"):
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    found = []
    for table, family in (("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6)):
        for row in Path(table).read_text().splitlines()[1:]:
            cols = row.split()
            if cols[9] in inodes:
                found.append((cols[3], _address(cols[1], family), _address(cols[2], family)))
    return found


def _loopback_address(address: str) -> bool:
    host = address.rsplit(":", 1)[0]
    return host.startswith("127.") or host in ("::1", "0.0.0.0", "::")


@needs_gradio
@pytest.mark.skipif(not Path("/proc/net/tcp").is_file(), reason="needs Linux's /proc/net/tcp")
def test_app_listens_on_loopback_only_and_cleans_up() -> None:
    port = _free_port()
    app = _App(port)
    try:
        assert app.url == f"http://127.0.0.1:{port}/"
        with urllib.request.urlopen(app.url, timeout=30) as response:
            assert response.status == 200 and b"<html" in response.read()
        held = _sockets(_pids(app.process.pid))
        listening = [local for state, local, _ in held if state == "0A"]
        assert f"127.0.0.1:{port}" in listening, held
        assert all(local.startswith("127.0.0.1:") for local in listening), held
        # and it has called nowhere: no connection to an address off this machine
        assert all(_loopback_address(remote) for _, _, remote in held), held
        assert app.folder.is_dir()
    finally:
        code = app.stop()
    assert code == 143, "".join(app.lines)  # SIGTERM, handled like the other commands
    assert not app.folder.exists()


# --- the page, in a real browser ------------------------------------------------


@pytest.fixture(scope="module")
def served() -> Iterator[_App]:
    app = _App(_free_port())
    yield app
    app.stop()


@pytest.fixture
def browser(tmp_path: Path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    options.add_argument("--window-size=1400,1600")
    options.set_capability("goog:loggingPrefs", {"performance": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:  # the page as the test left it, kept with the test's files (CI's artifact)
        try:
            driver.save_screenshot(str(tmp_path / "lipgl_app_page.png"))
        finally:
            driver.quit()


def _requested(driver) -> set[str]:
    """Every URL the page asked for so far (Chrome's performance log)."""
    urls = set()
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            urls.add(message["params"]["request"]["url"])
    return urls


def _open(driver, app: _App):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(app.url)
    wait = WebDriverWait(driver, 60)
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#text textarea"))
    for name in ("face", "text", "audio", "speak", "video", "error"):
        assert driver.find_elements(By.ID, name), f"no element #{name}"
    return wait


def _wav_seconds(text: str, folder: Path) -> float:
    """The length of espeak-ng's speech of ``text``, made in a fresh process as the app's
    server makes it: espeak-ng keeps state between calls in one process (English after
    Japanese comes out 7 % slower), so this test process's own engine could differ."""
    import subprocess
    import sys

    path = folder / "expected.wav"
    code = "import sys; from lipgl.speech.tts import synthesize_timed as s; s(*sys.argv[1:])"
    subprocess.run([sys.executable, "-c", code, text, str(path)], check=True, timeout=60)
    with wave.open(str(path)) as w:
        return w.getnframes() / w.getframerate()


@needs_browser
def test_browser_speak_plays_and_downloads_an_h264_aac_video(
    served: _App, browser, tmp_path: Path
) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    _open(browser, served)
    sentence = "hello, how are you"
    browser.find_element(By.CSS_SELECTOR, "#text textarea").send_keys(sentence)
    browser.find_element(By.ID, "speak").click()
    WebDriverWait(browser, 300).until(
        lambda d: d.find_elements(By.CSS_SELECTOR, "#video video[src]")
    )
    src = browser.find_element(By.CSS_SELECTOR, "#video video").get_attribute("src")
    browser.save_screenshot(str(tmp_path / "lipgl_app_speak.png"))  # the CI artifact
    assert browser.find_element(By.ID, "error").text.strip() == ""
    assert src.startswith(served.url), src

    out = tmp_path / "fetched.mp4"
    with urllib.request.urlopen(src, timeout=60) as response:
        out.write_bytes(response.read())
    info = probe(out)
    assert info["codec"] == "h264" and info["audio_codec"] == "aac", info
    assert (info["width"], info["height"]) == (360, 288)  # the shipped real face
    seconds = _wav_seconds(sentence, tmp_path)
    assert info["audio_duration"] == pytest.approx(seconds, abs=0.05), (info, seconds)
    assert info["duration"] == pytest.approx(seconds, abs=0.05), (info, seconds)
    # the MP4 and the cues are offered for download
    links = [a.get_attribute("href") for a in browser.find_elements(By.CSS_SELECTOR, "a[href]")]
    assert any(h and h.endswith(".mp4") for h in links), links
    assert any(h and h.endswith(".tsv") for h in links), links
    # nothing left the machine: every request went to the page's own server
    outside = {u for u in _requested(browser) if not u.startswith((served.url, "data:", "blob:"))}
    assert not outside, outside


@needs_browser
def test_browser_bad_upload_shows_lipgls_error_in_the_page(
    served: _App, browser, tmp_path: Path
) -> None:
    from selenium.webdriver.common.by import By

    wait = _open(browser, served)
    bad = tmp_path / "not_cues.tsv"
    bad.write_text("nothing here is a cue\n")
    browser.find_element(By.CSS_SELECTOR, "#cues input[type=file]").send_keys(str(bad))
    # uploaded once the file offers its server copy (a link ending in its name)
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#cues a[href$='/not_cues.tsv']"))
    browser.find_element(By.ID, "speak").click()
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#error .lipgl-error"))
    message = browser.find_element(By.CSS_SELECTOR, "#error .lipgl-error").text
    browser.save_screenshot(str(tmp_path / "lipgl_app_error.png"))
    assert "not_cues.tsv" in message, message
    assert str(served.folder) not in message  # the upload by its name, not its server path
    assert "Traceback" not in browser.page_source
    assert not browser.find_elements(By.CSS_SELECTOR, "#video video[src]")


@needs_browser
def test_closing_the_page_removes_its_files(served: _App, tmp_path: Path) -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    before = set(served.folder.glob("session-*"))
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        wait = _open(driver, served)
        cues = _cue_file(tmp_path / "cues.tsv")
        driver.find_element(By.CSS_SELECTOR, "#cues input[type=file]").send_keys(str(cues))
        wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#cues a[href$='/cues.tsv']"))
        driver.find_element(By.ID, "speak").click()  # the real face says the cues
        WebDriverWait(driver, 300).until(
            lambda d: d.find_elements(By.CSS_SELECTOR, "#video video[src]")
        )
        made = set(served.folder.glob("session-*")) - before
        assert len(made) == 1 and list(next(iter(made)).glob("*.mp4")), made
    finally:
        driver.quit()
    deadline = time.monotonic() + 60
    while next(iter(made)).exists() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not next(iter(made)).exists()


@pytest.mark.skipif(not (HAVE_GRADIO and ESPEAK), reason="needs lipgl[app] and espeak-ng")
def test_readme_gradio_client_example_runs(served: _App, tmp_path: Path, monkeypatch) -> None:
    """The README's gradio_client block, as written, against the page's own server."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme[readme.index("## The web page") :]
    (code,) = re.findall(r"```py\n(.*?)```", section[: section.index("\n## ", 3)], flags=re.S)
    assert "http://127.0.0.1:7860/" in code
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(
        compile(code.replace("http://127.0.0.1:7860/", served.url), "README.md", "exec"), namespace
    )
    assert namespace["error"] == ""
    info = probe(namespace["mp4"])
    assert info["codec"] == "h264" and info["audio_codec"] == "aac"
    assert Path(namespace["cues"]).read_text().strip()
