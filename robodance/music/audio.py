"""Audio files in and out: decode WAV, MP3 and OGG to mono float32; write them for clicks and tests.

Decoding goes through PyAV (the FFmpeg it bundles decodes PCM WAV, MP3, Vorbis and Opus, among
others), with FFmpeg's resampler doing the down-mix to mono and the rate conversion in one pass
(its down-mix adds the channels at -3 dB each, so a sound on one channel only comes out at 0.71x).
Every way a file can be wrong is a one-line :class:`~robodance.errors.FormatError` naming the file:
not audio, empty, no audio stream, an unsupported codec, corrupt data, a WAV cut short (its header
promises more audio than the file holds: FFmpeg would decode the part that is there without a
word), digital silence, too long. A quiet song (peak below -40 dBFS) is not an error: it is
decoded as it is, with a warning, and the beat tracker works on it normalised.

MP3 encoder delay: an MP3 encoder puts 576 samples of silence before the music and the decoder
adds 529 more; an MP3 with a LAME/Xing header says how many, and FFmpeg drops them. An MP3 without
that header (some encoders, streams cut from a radio recording) would play 1105 samples (25 ms at
44.1 kHz) late: :func:`load_audio` drops the delay then, so the beats found are the song's.

"Shorter than one bar" needs a tempo, so :mod:`robodance.music.beats` checks it.
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from robodance._types import F32
from robodance.errors import FormatError, OutputError
from robodance.io import PathLike, atomic_output, check_input_file

__all__ = [
    "DEFAULT_RATE",
    "MAX_SECONDS",
    "QUIET_DBFS",
    "SILENCE_DBFS",
    "Audio",
    "file_sha256",
    "load_audio",
    "save_audio",
]

log = logging.getLogger(__name__)

#: Analysis rate, Hz. librosa's default; beats need nothing above 11 kHz.
DEFAULT_RATE: Final[int] = 22050
#: A track whose peak is below this (dBFS) is silent: nothing in it is above half the least
#: significant bit of 16-bit audio (-96 dBFS), so there is nothing to find beats in.
SILENCE_DBFS: Final[float] = -96.0
#: A track whose peak is below this (dBFS) is quiet: decoded as it is, with a warning (a recording
#: level set far too low, a fade-in cut out); the beat tracker normalises it.
QUIET_DBFS: Final[float] = -40.0
#: Samples an MP3 encoder (576) and decoder (529) put before the music: LAME's documented delay.
MP3_DELAY: Final[int] = 576 + 529
#: Longest track accepted, s: 20 minutes (longer than any piece a robot dances to in one go; the
#: beat alignment's table grows with the square of the length).
MAX_SECONDS: Final[float] = 1200.0

_FORMATS = "WAV, MP3 or OGG"


@dataclass(frozen=True)
class Audio:
    """A decoded track.

    Attributes:
        samples: (N,) float32 mono, full scale = 1.0.
        rate: Sample rate, Hz.
        path: The file it came from (None when synthesised).
        codec: Decoder name (``pcm_s16le``, ``mp3float``, ``vorbis``, ``opus``...).
        source_rate: The file's own sample rate, Hz.
        source_channels: The file's channel count before the down-mix.
    """

    samples: F32
    rate: int
    path: Path | None = None
    codec: str = ""
    source_rate: int = 0
    source_channels: int = 0

    @property
    def duration(self) -> float:
        """Length in s."""
        return float(self.samples.shape[0] / self.rate)

    @property
    def name(self) -> str:
        return self.path.name if self.path is not None else "<synthetic>"

    @property
    def peak_dbfs(self) -> float:
        """Peak level, dBFS (-inf for digital silence)."""
        peak = float(np.max(np.abs(self.samples))) if self.samples.size else 0.0
        return 20 * math.log10(peak) if peak > 0 else -math.inf

    @property
    def quiet(self) -> bool:
        """True when the peak is below :data:`QUIET_DBFS`."""
        return self.peak_dbfs < QUIET_DBFS

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (name, duration, codec, rates, sha256 of the file)."""
        d: dict[str, Any] = {
            "name": self.name,
            "duration": round(self.duration, 4),
            "codec": self.codec,
            "source_rate": self.source_rate,
            "source_channels": self.source_channels,
        }
        if self.path is not None:
            d["sha256"] = file_sha256(self.path)
        return d


def file_sha256(path: PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_audio(path: PathLike, *, rate: int = DEFAULT_RATE) -> Audio:
    """Decode ``path`` to mono float32 at ``rate`` Hz.

    Raises:
        FormatError: the file is missing, empty, not audio, has no audio stream or an
            unsupported codec, is corrupt, silent, or longer than :data:`MAX_SECONDS`.
    """
    import av

    p = check_input_file(path, what="audio file")
    if p.stat().st_size == 0:
        raise FormatError(f"{p}: empty file (0 bytes); expected {_FORMATS} audio")
    _check_wav_length(p)
    try:
        container = av.open(str(p), mode="r")
    except (av.error.FFmpegError, UnicodeDecodeError) as e:
        raise FormatError(f"{p}: not an audio file ({_ffmpeg_reason(e)}); expected {_FORMATS}") from e
    with container:
        if not container.streams.audio:
            kinds = sorted({s.type for s in container.streams})
            found = f"only {', '.join(kinds)} streams" if kinds else "no streams"
            raise FormatError(f"{p}: no audio stream ({found}); expected {_FORMATS} audio")
        stream = container.streams.audio[0]
        ctx = stream.codec_context
        if ctx is None:
            raise FormatError(
                f"{p}: unsupported audio codec in this {container.format.name} file (no decoder for it); "
                f"use {_FORMATS} (PCM WAV, MP3, Vorbis or Opus)"
            )
        codec = ctx.name
        skip = _mp3_delay(p, container) if codec.startswith("mp3") else 0
        source_rate = int(ctx.sample_rate or 0)
        source_channels = int(ctx.channels or 0)
        resampler = av.AudioResampler(format="flt", layout="mono", rate=rate)
        chunks: list[F32] = []
        n = 0
        limit = int(MAX_SECONDS * rate)
        try:
            for frame in container.decode(stream):
                for out in resampler.resample(frame):
                    a = out.to_ndarray().reshape(-1).astype(np.float32, copy=False)
                    chunks.append(a)
                    n += a.shape[0]
                if n > limit:
                    raise FormatError(
                        f"{p}: longer than {MAX_SECONDS / 60:.0f} minutes; cut the part to dance to first"
                    )
            for out in resampler.resample(None):
                chunks.append(out.to_ndarray().reshape(-1).astype(np.float32, copy=False))
        except av.error.DecoderNotFoundError as e:
            raise FormatError(f"{p}: unsupported audio codec {codec!r}; use {_FORMATS}") from e
        except av.error.FFmpegError as e:
            raise FormatError(f"{p}: corrupt {codec} audio ({_ffmpeg_reason(e)})") from e
    samples = np.concatenate(chunks) if chunks else np.zeros(0, np.float32)
    if skip:
        drop = round(skip * rate / max(1, source_rate))
        log.debug("%s: no encoder-delay header; dropping %d samples of MP3 delay", p, skip)
        samples = samples[drop:]
    if samples.size == 0:
        raise FormatError(f"{p}: the audio stream holds no samples")
    if not np.all(np.isfinite(samples)):
        raise FormatError(f"{p}: the audio holds NaN or infinite samples")
    peak = float(np.max(np.abs(samples)))
    if peak < 10 ** (SILENCE_DBFS / 20):
        level = "digital silence" if peak == 0 else f"peak {20 * math.log10(peak):.0f} dBFS"
        raise FormatError(f"{p}: silent ({level}); there are no beats to dance to")
    if peak < 10 ** (QUIET_DBFS / 20):
        log.warning("%s: quiet (peak %.0f dBFS); its beats are found as if it were louder", p.name,
                    20 * math.log10(peak))  # fmt: skip
    log.debug("%s: %s, %d Hz x %d ch -> %.2f s mono at %d Hz", p, codec, source_rate, source_channels,
              samples.size / rate, rate)  # fmt: skip
    return Audio(samples, rate, p, codec, source_rate, source_channels)


def _check_wav_length(p: Path) -> None:
    """FormatError when a RIFF/WAVE file's ``data`` chunk claims more bytes than the file holds.

    A size of 0 or 0xFFFFFFFF (a stream written before its length was known) is not a claim.
    """
    with p.open("rb") as f:
        head = f.read(12)
        if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
            return
        size = p.stat().st_size
        pos = 12
        byte_rate = 0
        while pos + 8 <= size:
            f.seek(pos)
            chunk = f.read(8)
            cid, n = chunk[:4], int.from_bytes(chunk[4:8], "little")
            if cid == b"fmt ":
                fmt = f.read(min(n, 16))
                if len(fmt) >= 12:
                    byte_rate = int.from_bytes(fmt[8:12], "little")
            if cid == b"data":
                have = size - pos - 8
                if n in (0, 0xFFFFFFFF) or n <= have:
                    return
                if byte_rate > 0:
                    promised = f"{n / byte_rate:.2f} s of audio, the file holds {have / byte_rate:.2f} s"
                else:
                    promised = f"{n} bytes of audio, the file holds {have}"
                raise FormatError(f"{p}: truncated WAV: its header promises {promised} "
                                  "(an unfinished download or copy?)")  # fmt: skip
            pos += 8 + n + (n & 1)


def _mp3_delay(p: Path, container: Any) -> int:
    """Samples of encoder + decoder delay to drop from an MP3 that does not say how many.

    FFmpeg reads the LAME/Xing (``Info``/``Xing`` tag) or VBRI header and drops the delay itself;
    then this returns 0. Without such a header it returns :data:`MP3_DELAY`.
    """
    with p.open("rb") as f:
        head = f.read(1 << 16)
    if head[:3] == b"ID3" and len(head) >= 10:  # skip an ID3v2 tag: syncsafe size
        tag = 10 + (
            (head[6] & 0x7F) << 21 | (head[7] & 0x7F) << 14 | (head[8] & 0x7F) << 7 | (head[9] & 0x7F)
        )
        with p.open("rb") as f:
            f.seek(tag)
            head = f.read(4096)
    else:
        head = head[:4096]
    # The first frame carries the tag within its first few hundred bytes.
    if any(t in head[:2048] for t in (b"Xing", b"Info", b"VBRI")):
        return 0
    return MP3_DELAY


def _ffmpeg_reason(e: BaseException) -> str:
    """FFmpeg's own words, without the errno and the file name it repeats."""
    msg = getattr(e, "strerror", None) or str(e)
    return str(msg).strip().rstrip(".").lower() or type(e).__name__


# -- writing ---------------------------------------------------------------------------------

#: suffix -> (container format, encoder candidates in order, channels). Vorbis is FFmpeg's
#: native encoder, flagged experimental and stereo-only; Opus in OGG is the fallback.
_ENCODERS: Final[dict[str, tuple[str, tuple[str, ...], int]]] = {
    ".wav": ("wav", ("pcm_s16le",), 1),
    ".mp3": ("mp3", ("libmp3lame", "mp3"), 1),
    ".ogg": ("ogg", ("vorbis", "libvorbis", "libopus"), 2),
    ".opus": ("ogg", ("libopus",), 1),
    ".flac": ("flac", ("flac",), 1),
    ".m4a": ("mp4", ("aac",), 1),
}
#: The audio formats :func:`save_audio` writes, by suffix.
WRITE_SUFFIXES: Final[tuple[str, ...]] = tuple(_ENCODERS)


def save_audio(path: PathLike, samples: F32, rate: int, *, codec: str | None = None) -> Path:
    """Write mono ``samples`` ((N,) float32, full scale 1.0) to ``path``, atomically.

    The format follows the suffix: ``.wav`` (16-bit PCM), ``.mp3``, ``.ogg`` (Vorbis, else Opus),
    ``.opus``, ``.flac``, ``.m4a`` (AAC). ``codec`` forces an encoder.
    """
    import av

    p = Path(path)
    try:
        fmt, candidates, channels = _ENCODERS[p.suffix.lower()]
    except KeyError:
        raise OutputError(f"{p}: cannot write audio as {p.suffix or 'no suffix'!r}; "
                          f"use one of {', '.join(_ENCODERS)}") from None  # fmt: skip
    x = np.clip(np.asarray(samples, dtype=np.float32).reshape(-1), -1.0, 1.0)
    errors: list[str] = []
    for name in (codec,) if codec else candidates:
        try:
            with atomic_output(p) as tmp:
                _encode(tmp, fmt, name, x, rate, channels)
            return p
        except (av.error.FFmpegError, ValueError) as e:
            errors.append(f"{name}: {e}")
            log.debug("encoder %s failed: %s", name, e)
    raise OutputError(f"{p}: no working encoder ({'; '.join(errors)})")


def _encode(path: Path, fmt: str, codec: str, x: F32, rate: int, channels: int) -> None:
    import av

    layout = "stereo" if channels == 2 else "mono"
    with av.open(str(path), mode="w", format=fmt) as out:
        # Opus only runs at 48 kHz; everything else keeps the input rate.
        out_rate = 48000 if "opus" in codec else rate
        stream = out.add_stream(codec, rate=out_rate)
        if not isinstance(stream, av.audio.stream.AudioStream):
            raise ValueError(f"{codec} is not an audio encoder")
        stream.layout = layout
        if codec == "vorbis":
            stream.codec_context.options = {"strict": "experimental"}
        sample_fmt = stream.codec_context.format.name if stream.codec_context.format else "fltp"
        resampler = av.AudioResampler(format=sample_fmt, layout=layout, rate=out_rate)
        block = 1 << 15
        for start in range(0, x.shape[0], block):
            frame = av.AudioFrame.from_ndarray(x[None, start : start + block], format="flt", layout="mono")
            frame.sample_rate = rate
            for f in resampler.resample(frame):
                for packet in stream.encode(f):
                    out.mux(packet)
        for f in resampler.resample(None):
            for packet in stream.encode(f):
                out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)
