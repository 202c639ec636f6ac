"""The page of ``lipgl app``: gradio's layout over :mod:`lipgl.app.jobs`, served locally.

gradio is imported inside :func:`build_page` (the optional ``lipgl[app]`` extra),
after the environment turns its analytics off. The page makes no request
outside the machine: no analytics or version check (``GRADIO_ANALYTICS_ENABLED``),
no share link, no server-side rendering through Node, and the theme's fonts are
the system's. Elements that tests and scripts use carry stable ids (``elem_id``):
``face``, ``text``, ``audio``, ``speak``, ``video``, ``error`` and the others
named in :data:`ELEMENT_IDS`.
"""

# No ``from __future__ import annotations`` here: gradio reads the handlers'
# ``request: gr.Request`` annotations as objects to pass each its browser session.
import contextvars
import functools
import html
import os
import re
import threading
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

from lipgl.app.jobs import (
    FACE_CLIP,
    FACE_PHOTOS,
    MAX_SECONDS,
    MAX_TEXT,
    MAX_UPLOAD_MB,
    Progress,
    Sessions,
    dub_job,
    face_choices,
    face_sheet,
    make_face,
    message_of,
    shipped_face,
    speak_job,
)
from lipgl.demo import attribution, grid_face_dir

__all__ = ["build_page", "serve", "ELEMENT_IDS", "ENVIRONMENT", "HOST", "PORT"]

HOST = "127.0.0.1"
PORT = 7860
#: set before gradio is imported: no analytics, version check or telemetry
ENVIRONMENT = {
    "GRADIO_ANALYTICS_ENABLED": "False",
    "HF_HUB_DISABLE_TELEMETRY": "1",
    "HF_HUB_OFFLINE": "1",
}
#: the ids of the page's elements, for tests and scripts (gradio's elem_id)
ELEMENT_IDS = (
    "face",
    "photos",
    "labels",
    "clip",
    "words",
    "sheet",
    "text",
    "lang",
    "audio",
    "transcript",
    "cues",
    "speak",
    "video",
    "download",
    "cues_download",
    "footage",
    "dub_text",
    "dub_audio",
    "dub",
    "dub_video",
    "error",
)

_INTRO = """# lipgl
Talking-face video from a few real photos (Gao, Mukaigawa & Ohta). Pick a face,
then say something: text, speech audio or mouth cues; or dub a clip. Uploads up to
{mb} MB each; speech up to {seconds} s; text up to {chars} characters. Everything
stays on this machine, in a temporary folder removed when this page is closed.
"""


def _gradio():
    """gradio, imported after the environment that keeps it from calling out."""
    os.environ.update(ENVIRONMENT)
    import gradio

    return gradio


def _session(request) -> str:
    """The browser session's id (gradio's session hash); scripts without one share 'api'."""
    return getattr(request, "session_hash", None) or "api"


def _reporter(progress) -> Progress:
    """gradio's progress as a callable the encoder's thread may call too.

    gradio finds the event to update through context variables of the handler's
    thread; a copy of that context, entered under a lock, carries them to the others.
    """
    context = contextvars.copy_context()
    lock = threading.Lock()

    def report(fraction: float, what: str) -> None:
        with lock:
            context.run(progress, fraction, desc=what)

    return report


def _error_html(error: BaseException | None, root: Path | None = None) -> str:
    """The error box's content: the message, with uploads named by their file names.

    An upload's path on the server (``ROOT/gradio/<hash>/a.png``) means nothing to
    the person who uploaded ``a.png``.
    """
    if error is None:
        return ""
    message = message_of(error)
    if root is not None:
        message = re.sub(re.escape(str(root)) + r"/\S*/", "", message)
    return f'<div class="lipgl-error" role="alert">{html.escape(message)}</div>'


def _face_inputs_for(choice: str):
    """Show the photo inputs for uploaded photos, the clip inputs for a clip."""
    gr = _gradio()
    photos, clip = choice == FACE_PHOTOS, choice == FACE_CLIP
    return (
        gr.update(visible=photos),
        gr.update(visible=photos),
        gr.update(visible=clip),
        gr.update(visible=clip),
    )


def _handlers(gr, sessions: Sessions) -> SimpleNamespace:
    """The page's event handlers, each running its job in ``sessions``' workspaces."""

    @functools.lru_cache(maxsize=8)
    def shipped_sheet(choice: str):
        return face_sheet(shipped_face(choice))

    def on_face(
        choice,
        photos,
        labels,
        clip,
        words,
        request: gr.Request,
        progress=gr.Progress(),  # noqa: B008 (gradio finds its tracker here)
    ):
        """The chosen face's inspection sheet (a face from uploads is built here)."""
        try:
            if shipped_face(choice) is not None:  # read-only: no job, drawn once
                return shipped_sheet(choice), _error_html(None)
            with sessions.job(_session(request)) as space:
                face = make_face(space, choice, photos, labels, clip, words, _reporter(progress))
                return face_sheet(face), _error_html(None)
        except Exception as error:  # every failure is a message in the page
            return None, _error_html(error, sessions.root)

    def run_job(request, progress, face_inputs, work, outputs: int):
        """One job in the browser session's workspace; a failure is a message in the page."""
        report = _reporter(progress)
        try:
            with sessions.job(_session(request)) as space:
                face = make_face(space, *face_inputs, report)
                return (*work(space, face, report), _error_html(None))
        except Exception as error:  # every failure is a message in the page
            return (*[None] * outputs, _error_html(error, sessions.root))

    def on_speak(
        choice,
        photos,
        labels,
        clip,
        words,
        text,
        lang,
        audio,
        transcript,
        cues,
        request: gr.Request,
        progress=gr.Progress(),  # noqa: B008 (gradio finds its tracker here)
    ):
        """Speak: the face says the text, audio or cues; the MP4 and the cues to download."""

        def work(space, face, report):
            video, cue_file = speak_job(
                space, face, text, lang, audio, transcript, cues, progress=report
            )
            return str(video), str(video), str(cue_file)

        face = (choice, photos, labels, clip, words)
        return run_job(request, progress, face, work, outputs=3)

    def on_dub(
        choice,
        photos,
        labels,
        clip,
        words,
        footage,
        text,
        lang,
        audio,
        transcript,
        request: gr.Request,
        progress=gr.Progress(),  # noqa: B008 (gradio finds its tracker here)
    ):
        """Dub: the footage's mouth says the text or audio."""

        def work(space, face, report):
            return (str(dub_job(space, face, footage, text, lang, audio, transcript, report)),)

        face = (choice, photos, labels, clip, words)
        return run_job(request, progress, face, work, outputs=1)

    def on_close(request: gr.Request) -> None:
        sessions.end(_session(request))

    return SimpleNamespace(
        on_face=on_face,
        on_speak=on_speak,
        on_dub=on_dub,
        on_close=on_close,
    )


def _speak_tab(gr) -> SimpleNamespace:
    """The Speak tab: what to say, and the video and cues made."""
    with gr.Row():
        with gr.Column():
            text = gr.Textbox(
                label="Text to say (espeak-ng)",
                placeholder="hello, how are you",
                lines=2,
                elem_id="text",
            )
            lang = gr.Radio(
                ["en", "ja"],
                value="en",
                label="Language (ja: romaji, kana or kanji)",
                elem_id="lang",
            )
            audio = gr.Audio(
                type="filepath",
                format=None,
                sources=["upload", "microphone"],
                label="Or speech audio (needs lipgl[speech])",
                elem_id="audio",
            )
            transcript = gr.Textbox(value="", label="Its words (optional)", elem_id="transcript")
            cues = gr.File(
                label="Or a cue file: Rhubarb TSV, XML, JSON or Moho DAT, or 'start end label' TSV",
                elem_id="cues",
            )
            speak = gr.Button("Speak", variant="primary", elem_id="speak")
        with gr.Column():
            video = gr.Video(
                label="Preview",
                elem_id="video",
                interactive=False,
                buttons=["download"],
            )
            download = gr.File(label="The MP4", elem_id="download")
            cues_download = gr.File(label="Its mouth cues (Rhubarb TSV)", elem_id="cues_download")
    return SimpleNamespace(
        text=text,
        lang=lang,
        audio=audio,
        transcript=transcript,
        cues=cues,
        speak=speak,
        video=video,
        download=download,
        cues_download=cues_download,
    )


def _dub_tab(gr) -> SimpleNamespace:
    """The Dub tab: the footage and what it should say, and the dubbed video."""
    with gr.Row():
        with gr.Column():
            footage = gr.File(
                file_types=["video"],
                label="Footage of a face (needs lipgl[track])",
                elem_id="footage",
            )
            dub_text = gr.Textbox(label="Text to say", lines=2, elem_id="dub_text")
            dub_lang = gr.Radio(["en", "ja"], value="en", label="Language")
            dub_audio = gr.Audio(
                type="filepath",
                format=None,
                sources=["upload", "microphone"],
                label="Or speech audio",
                elem_id="dub_audio",
            )
            dub_transcript = gr.Textbox(value="", label="Its words (optional)")
            dub_button = gr.Button("Dub", variant="primary", elem_id="dub")
        with gr.Column():
            dub_video = gr.Video(
                label="Dubbed (preview and download)",
                elem_id="dub_video",
                interactive=False,
                buttons=["download"],
            )
    return SimpleNamespace(
        footage=footage,
        dub_text=dub_text,
        dub_lang=dub_lang,
        dub_audio=dub_audio,
        dub_transcript=dub_transcript,
        dub_button=dub_button,
        dub_video=dub_video,
    )


def build_page(sessions: Sessions):
    """The page's gradio Blocks, its jobs run in ``sessions``' workspaces.

    Returns
    -------
    gradio.Blocks
        Not launched: :func:`serve` launches it (tests may mount it themselves).
    """
    gr = _gradio()
    choices = face_choices()

    on = _handlers(gr, sessions)
    credit = attribution(grid_face_dir())
    with gr.Blocks(title="lipgl", analytics_enabled=False, delete_cache=(600, 3600)) as page:
        gr.Markdown(
            _INTRO.format(mb=MAX_UPLOAD_MB, seconds=int(MAX_SECONDS), chars=MAX_TEXT),
            elem_id="intro",
        )
        error = gr.HTML(elem_id="error")
        with gr.Row():
            with gr.Column(scale=1):
                face = gr.Dropdown(choices, value=choices[0], label="Face", elem_id="face")
                photos = gr.File(
                    file_count="multiple",
                    file_types=["image"],
                    label="Photos of one face, one per mouth shape (A I U E O N ...)",
                    elem_id="photos",
                    visible=False,
                )
                labels = gr.Textbox(
                    value="A,I,U,E,O,N",
                    label="Their labels, in upload order (empty: each file's name)",
                    elem_id="labels",
                    visible=False,
                )
                clip = gr.File(
                    file_types=["video"],
                    label="A clip of the face talking, with its sound (needs lipgl[track,speech])",
                    elem_id="clip",
                    visible=False,
                )
                words = gr.Textbox(
                    value="",  # a default: API callers may leave it out
                    label="The clip's words (optional: better visemes)",
                    elem_id="words",
                    visible=False,
                )
                check = gr.Button("Show the face's bases", elem_id="check")
            with gr.Column(scale=2):
                sheet = gr.Image(
                    label="Inspection sheet: each base with its points and mesh",
                    elem_id="sheet",
                    interactive=False,
                    buttons=["download", "fullscreen"],  # no "share": it posts to a hub
                )
        with gr.Tabs():
            with gr.Tab("Speak", elem_id="speak_tab"):
                sp = _speak_tab(gr)
            with gr.Tab("Dub", elem_id="dub_tab"):
                db = _dub_tab(gr)
        if credit:
            gr.Markdown(f"The real face: {html.escape(credit)}.", elem_id="credit")

        face_controls = [face, photos, labels, clip, words]
        face.change(_face_inputs_for, face, [photos, labels, clip, words], api_name=False)
        # progress shows on the picture or video, not over the error box
        check.click(
            on.on_face, face_controls, [sheet, error], api_name="face_sheet", show_progress_on=sheet
        )
        sp.speak.click(
            on.on_speak,
            [*face_controls, sp.text, sp.lang, sp.audio, sp.transcript, sp.cues],
            [sp.video, sp.download, sp.cues_download, error],
            api_name="speak",
            show_progress_on=sp.video,
        )
        db.dub_button.click(
            on.on_dub,
            [*face_controls, db.footage, db.dub_text, db.dub_lang, db.dub_audio, db.dub_transcript],
            [db.dub_video, error],
            api_name="dub",
            show_progress_on=db.dub_video,
        )
        page.load(on.on_face, face_controls, [sheet, error], api_name=False, show_progress_on=sheet)
        page.unload(on.on_close)
    return page


def serve(
    host: str = HOST,
    port: int = PORT,
    root: str | Path | None = None,
    on_ready: Callable[[str, Path], None] | None = None,
) -> None:
    """Serve the page until interrupted, then remove every file it made.

    Parameters
    ----------
    host, port : where to listen (default 127.0.0.1:7860: this machine only).
    root : folder for the sessions' files and gradio's uploads (default: a new
        temporary folder); removed when the server stops.
    on_ready : called with the page's URL and the folder once it serves.
    """
    sessions = Sessions(root)
    # gradio keeps uploads and served copies in GRADIO_TEMP_DIR: inside our folder,
    # so that they go when it goes. Read when gradio is imported, so set first.
    os.environ["GRADIO_TEMP_DIR"] = str(sessions.root / "gradio")
    try:
        gr = _gradio()
        page = build_page(sessions)
        theme = gr.themes.Default(
            font=["ui-sans-serif", "system-ui", "sans-serif"],
            font_mono=["ui-monospace", "monospace"],
        )
        page.queue(default_concurrency_limit=2)
        page.launch(
            server_name=host,
            server_port=port,
            share=False,
            inbrowser=False,
            prevent_thread_lock=True,
            quiet=True,
            max_file_size=f"{MAX_UPLOAD_MB}mb",
            allowed_paths=[str(sessions.root)],
            ssr_mode=False,
            pwa=False,
            mcp_server=False,
            enable_monitoring=False,
            footer_links=["api"],
            theme=theme,
            css=".lipgl-error{color:#b00020;font-weight:600;padding:4px 0}",
        )
        try:
            if on_ready is not None:
                on_ready(page.local_url, sessions.root)
            page.block_thread()
        finally:
            page.close()
    finally:
        sessions.close()
