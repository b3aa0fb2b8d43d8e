"""Camera effects applied to clean renders: exposure, gain, white balance, blur, noise, JPEG.

The two cameras share a drawn base setting and each deviates a little from it (real
rigs differ in exposure and colour balance between their cameras). Every choice goes into
the returned dict, which the writer stores in meta.json.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rapnet.errors import ConfigError

__all__ = ["SensorConfig", "draw_sensor", "apply_sensor"]


@dataclass(frozen=True)
class SensorConfig:
    """Ranges of the camera effects (all drawn uniformly).

    Attributes:
        exposure: global gain range of the pair.
        camera_gain_spread: relative gain difference of each camera from the pair's.
        white_balance_spread: per-channel gain spread of the pair.
        camera_wb_spread: extra per-camera, per-channel spread.
        gamma: gamma range.
        blur_p, blur_sigma_px: probability and sigma range of a Gaussian blur (defocus).
        noise_read: read-noise sigma range (grey levels); shot noise scales with sqrt(level).
        noise_shot: shot-noise factor range.
        jpeg_p, jpeg_quality: probability and quality range of a JPEG round trip.
        supersample_p: probability that colour is rendered 2x2 supersampled (pixel
            integration: antialiased edges as a real sensor sees them; 4x the fill cost).
    """

    exposure: tuple[float, float] = (0.7, 1.35)
    camera_gain_spread: float = 0.06
    white_balance_spread: float = 0.12
    camera_wb_spread: float = 0.03
    gamma: tuple[float, float] = (0.85, 1.15)
    blur_p: float = 0.3
    blur_sigma_px: tuple[float, float] = (0.3, 1.0)
    noise_read: tuple[float, float] = (0.0, 3.0)
    noise_shot: tuple[float, float] = (0.0, 0.4)
    jpeg_p: float = 0.3
    jpeg_quality: tuple[int, int] = (60, 95)
    supersample_p: float = 0.3

    def __post_init__(self) -> None:
        for name in ("exposure", "gamma", "blur_sigma_px", "noise_read", "noise_shot", "jpeg_quality"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ConfigError(f"sensor.{name}: expected 0 <= low <= high, got ({lo}, {hi})")
        for name in ("blur_p", "jpeg_p", "supersample_p"):
            if not 0 <= getattr(self, name) <= 1:
                raise ConfigError(f"sensor.{name}: expected a probability in [0, 1], got {getattr(self, name)}")
        if not 1 <= self.jpeg_quality[0] <= self.jpeg_quality[1] <= 100:
            raise ConfigError(f"sensor.jpeg_quality: expected 1..100, got {self.jpeg_quality}")


def draw_sensor(rng: np.random.Generator, cfg: SensorConfig) -> dict:
    """Draw the camera settings of one pair: {'supersample': 1|2, 'left': {...}, 'right': {...}}."""
    exposure = rng.uniform(*cfg.exposure)
    wb = 1.0 + rng.uniform(-cfg.white_balance_spread, cfg.white_balance_spread, 3)
    gamma = rng.uniform(*cfg.gamma)
    blur = rng.random() < cfg.blur_p
    sigma = rng.uniform(*cfg.blur_sigma_px)
    read, shot = rng.uniform(*cfg.noise_read), rng.uniform(*cfg.noise_shot)
    jpeg = rng.random() < cfg.jpeg_p
    quality = int(rng.integers(cfg.jpeg_quality[0], cfg.jpeg_quality[1] + 1))
    out = {"supersample": 2 if rng.random() < cfg.supersample_p else 1}
    for cam in ("left", "right"):
        g = exposure * (1.0 + rng.uniform(-cfg.camera_gain_spread, cfg.camera_gain_spread))
        w = wb * (1.0 + rng.uniform(-cfg.camera_wb_spread, cfg.camera_wb_spread, 3))
        out[cam] = {"gain": round(float(g), 5), "wb_rgb": [round(float(v), 5) for v in w],
                    "gamma": round(float(gamma), 5),
                    "blur_sigma_px": round(float(sigma * rng.uniform(0.9, 1.1)), 4) if blur else 0.0,
                    "noise_read": round(float(read), 4), "noise_shot": round(float(shot), 4),
                    "jpeg_quality": quality if jpeg else 0,
                    "noise_seed": int(rng.integers(0, 2**31 - 1))}
    return out


def apply_sensor(rgb: np.ndarray, s: dict) -> np.ndarray:
    """Apply one camera's settings ``s`` (from :func:`draw_sensor`) to a uint8 RGB image.

    Gain, white balance and gamma go through one 256-entry table per channel; blur,
    then signal-dependent noise (sigma^2 = read^2 + shot^2 * level), then JPEG.
    """
    levels = np.arange(256, dtype=np.float64) / 255.0
    gains = float(s["gain"]) * np.asarray(s["wb_rgb"], np.float64)
    lut = np.stack([np.clip(levels * g, 0.0, 1.0) ** (1.0 / float(s["gamma"])) * 255.0 for g in gains], axis=1)
    out = np.empty_like(rgb)
    for c in range(3):
        out[..., c] = np.clip(np.rint(lut[:, c]), 0, 255).astype(np.uint8)[rgb[..., c]]
    if s["blur_sigma_px"] > 0:
        out = cv2.GaussianBlur(out, (0, 0), float(s["blur_sigma_px"]))
    if s["noise_read"] > 0 or s["noise_shot"] > 0:
        nrng = np.random.default_rng(int(s["noise_seed"]))
        sigma = np.sqrt(float(s["noise_read"]) ** 2 + float(s["noise_shot"]) ** 2 * np.arange(256)).astype(np.float32)
        x = out.astype(np.float32) + sigma[out] * nrng.standard_normal(out.shape, dtype=np.float32)
        out = np.clip(np.rint(x), 0, 255).astype(np.uint8)
    if s["jpeg_quality"]:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(s["jpeg_quality"])])
        if ok:
            out = np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
    return out
