from __future__ import annotations

import struct
from pathlib import Path

import av
import numpy as np
import pytest

from robodance.errors import FormatError, OutputError
from robodance.music.audio import file_sha256, load_audio, save_audio
from robodance.music.clicks import click_track

RATE = 22050


def onsets(x: np.ndarray, rate: int, threshold: float = 0.1) -> np.ndarray:
    """Times (s) where |x| first exceeds ``threshold`` after 50 ms of being below it."""
    loud = np.abs(x) > threshold
    idx = np.flatnonzero(loud)
    if idx.size == 0:
        return np.zeros(0)
    starts = idx[np.concatenate([[True], np.diff(idx) > 0.05 * rate])]
    return starts / rate


@pytest.fixture(scope="module")
def clicks() -> tuple[np.ndarray, np.ndarray]:
    s = click_track(120, 4.0, offset=0.25, rate=RATE)
    return s.samples, s.beats


@pytest.mark.parametrize(("suffix", "codec"), [(".wav", "pcm_s16le"), (".mp3", "mp3"), (".ogg", "vorbis"),
                                               (".opus", "opus"), (".flac", "flac")])  # fmt: skip
def test_round_trip_keeps_the_onsets(tmp_path: Path, clicks, suffix: str, codec: str) -> None:  # type: ignore[no-untyped-def]
    samples, beats = clicks
    path = save_audio(tmp_path / f"c{suffix}", samples, RATE)
    audio = load_audio(path)
    assert audio.rate == RATE
    assert audio.codec.startswith(codec)
    assert audio.samples.dtype == np.float32 and audio.samples.ndim == 1
    # Lossy codecs pad a frame or two; decoders trim their own delay.
    assert audio.duration == pytest.approx(4.0, abs=0.06)
    found = onsets(audio.samples, RATE)
    assert found.shape == beats.shape
    np.testing.assert_allclose(found, beats, atol=0.002)
    assert float(np.max(np.abs(audio.samples))) == pytest.approx(0.9, abs=0.1)


def test_resamples_and_downmixes(tmp_path: Path) -> None:
    rate, n = 44100, 44100
    t = np.arange(n) / rate
    left = (0.8 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)
    path = tmp_path / "stereo.wav"
    with av.open(str(path), "w") as out:
        stream = out.add_stream("pcm_s16le", rate=rate)
        stream.layout = "stereo"
        frame = av.AudioFrame.from_ndarray(
            np.stack([left, np.zeros_like(left)]).T.reshape(1, -1).copy(), format="flt", layout="stereo"
        )
        frame.sample_rate = rate
        resampler = av.AudioResampler(format="s16", layout="stereo", rate=rate)
        for f in [*resampler.resample(frame), *resampler.resample(None)]:
            for p in stream.encode(f):
                out.mux(p)
        for p in stream.encode(None):
            out.mux(p)
    audio = load_audio(path, rate=16000)
    assert (audio.source_rate, audio.source_channels, audio.rate) == (44100, 2, 16000)
    assert audio.samples.shape[0] == pytest.approx(16000, abs=2)
    # FFmpeg's down-mix adds the channels at -3 dB each: the left sine comes out at 0.8 / sqrt(2).
    assert float(np.max(np.abs(audio.samples))) == pytest.approx(0.8 / np.sqrt(2), abs=0.01)


def test_describe_has_the_hash(tmp_path: Path, clicks) -> None:  # type: ignore[no-untyped-def]
    path = save_audio(tmp_path / "c.wav", clicks[0], RATE)
    d = load_audio(path).describe()
    assert d["name"] == "c.wav"
    assert d["sha256"] == file_sha256(path) and len(d["sha256"]) == 64
    assert d["duration"] == pytest.approx(4.0)


def _wav_header(fmt_tag: int, n_bytes: int) -> bytes:
    return (b"RIFF" + struct.pack("<I", 36 + n_bytes) + b"WAVEfmt "
            + struct.pack("<IHHIIHH", 16, fmt_tag, 1, RATE, RATE * 2, 2, 16)
            + b"data" + struct.pack("<I", n_bytes))  # fmt: skip


def test_empty_file(tmp_path: Path) -> None:
    p = tmp_path / "empty.mp3"
    p.write_bytes(b"")
    with pytest.raises(FormatError, match=r"empty\.mp3: empty file \(0 bytes\)"):
        load_audio(p)


def test_not_audio(tmp_path: Path) -> None:
    p = tmp_path / "notes.wav"
    p.write_text("this is a shopping list, not a song\n" * 20)
    with pytest.raises(FormatError, match=r"notes\.wav: not an audio file .*expected WAV, MP3 or OGG"):
        load_audio(p)


def test_silent(tmp_path: Path) -> None:
    p = save_audio(tmp_path / "silence.wav", np.zeros(RATE * 5, np.float32), RATE)
    with pytest.raises(FormatError, match=r"silence\.wav: silent \(digital silence\)"):
        load_audio(p)


def test_below_the_16_bit_floor_is_silent(tmp_path: Path) -> None:
    samples = np.zeros(RATE, np.float32)
    samples[::100] = 1.2e-5  # -98 dBFS: under half a 16-bit step, nothing a song can hold
    p = save_audio(tmp_path / "hiss.flac", samples, RATE, codec="flac")
    with pytest.raises(FormatError, match=r"silent \(digital silence\)|silent \(peak -9\d dBFS\)"):
        load_audio(p)


def test_a_quiet_song_is_quiet_not_silent(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """A song peaking at -65 dBFS decodes with a warning, and its beats are found."""
    from robodance.music.beats import track_beats

    s = click_track(100, 12.0, offset=0.3, rate=RATE)
    quiet = (s.samples / np.abs(s.samples).max() * 10 ** (-65 / 20)).astype(np.float32)
    p = save_audio(tmp_path / "quiet.wav", quiet, RATE)
    with caplog.at_level("WARNING", logger="robodance.music.audio"):
        audio = load_audio(p)
    assert audio.quiet and audio.peak_dbfs == pytest.approx(-65, abs=0.5)
    assert "quiet (peak -65 dBFS)" in caplog.text
    grid = track_beats(audio)
    assert grid.tempo == pytest.approx(100, abs=1)
    assert np.abs(grid.beats[:, None] - s.beats[None, :]).min(axis=1).max() < 0.01


def test_a_truncated_wav_is_reported(tmp_path: Path) -> None:
    data = (np.sin(np.arange(RATE) * 0.1) * 8000).astype("<i2").tobytes()
    p = tmp_path / "cut.wav"
    p.write_bytes(_wav_header(1, 3 * len(data)) + data)  # the header promises 3 s, 1 s is there
    with pytest.raises(FormatError, match=r"cut\.wav: truncated WAV: its header promises 3\.00 s of audio, "
                       r"the file holds 1\.00 s"):  # fmt: skip
        load_audio(p)


def test_a_streamed_wav_without_a_length_is_not_truncated(tmp_path: Path) -> None:
    data = (np.sin(np.arange(RATE) * 0.1) * 8000).astype("<i2").tobytes()
    p = tmp_path / "stream.wav"
    p.write_bytes(_wav_header(1, 0) + data)  # size 0: written before the length was known
    header = bytearray(p.read_bytes())
    header[40:44] = b"\xff\xff\xff\xff"
    p.write_bytes(bytes(header))
    assert load_audio(p).duration == pytest.approx(1.0, abs=0.01)


def _mp3(path: Path, samples: np.ndarray, rate: int, *, xing: bool) -> None:
    with av.open(str(path), "w", format="mp3", options={} if xing else {"write_xing": "0"}) as out:
        st = out.add_stream("libmp3lame", rate=rate)
        st.layout = "mono"
        rs = av.AudioResampler(format=st.codec_context.format.name, layout="mono", rate=rate)
        fr = av.AudioFrame.from_ndarray(samples[None], format="flt", layout="mono")
        fr.sample_rate = rate
        for f in [*rs.resample(fr), *rs.resample(None)]:
            for pk in st.encode(f):
                out.mux(pk)
        for pk in st.encode(None):
            out.mux(pk)


@pytest.mark.parametrize("xing", [True, False])
def test_mp3_encoder_delay_is_removed(tmp_path: Path, xing: bool) -> None:
    """With or without the LAME/Xing header that states it, the 1105-sample (25 ms) MP3 delay is
    gone: the clicks come out where they went in."""
    s = click_track(120, 4.0, offset=0.25, rate=44100)
    p = tmp_path / "c.mp3"
    _mp3(p, s.samples, 44100, xing=xing)
    head = p.read_bytes()[:2048]
    assert (b"Xing" in head or b"Info" in head) == xing
    audio = load_audio(p, rate=44100)
    np.testing.assert_allclose(onsets(audio.samples, 44100), s.beats, atol=0.001)


def test_unsupported_codec(tmp_path: Path) -> None:
    data = np.zeros(RATE, "<i2").tobytes()
    p = tmp_path / "odd.wav"
    p.write_bytes(_wav_header(0x7777, len(data)) + data)
    with pytest.raises(FormatError, match=r"odd\.wav: unsupported audio codec"):
        load_audio(p)


def test_video_without_audio(tmp_path: Path) -> None:
    p = tmp_path / "dance.mp4"
    with av.open(str(p), "w") as out:
        stream = out.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = 32, 32, "yuv420p"
        for _ in range(3):
            frame = av.VideoFrame.from_ndarray(np.zeros((32, 32, 3), np.uint8), format="rgb24")
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)
    with pytest.raises(FormatError, match=r"dance\.mp4: no audio stream \(only video streams\)"):
        load_audio(p)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="no such audio file"):
        load_audio(tmp_path / "nope.wav")


def test_save_refuses_an_unknown_suffix(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match=r"cannot write audio as '\.xyz'"):
        save_audio(tmp_path / "a.xyz", np.zeros(10, np.float32), RATE)
    assert not list(tmp_path.iterdir())
