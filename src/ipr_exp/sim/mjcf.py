"""MJCF text for textures, materials and geoms, with what the tagger needs about each geom.

Every geom's hard-case tags, albedo and reflectivity are recorded where the geom is
written, from its material, so the per-pixel tags can never disagree with what was drawn.
Geom names carry one running counter for the whole scene: the order of calls names them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import textures as tx


class MjcfBuilder:
    """Collects the scene's asset and worldbody elements in the order they are written."""

    def __init__(self) -> None:
        self.assets: dict[str, bytes] = {}
        self.tex: list[str] = []
        self.mat: list[str] = []
        self.mat_albedo: dict[str, float] = {}
        self.mat_refl: set[str] = set()
        self.mat_tags: dict[str, int] = {}
        self.world: list[str] = []
        self.spec_tags: dict[str, int] = {}
        self.spec_albedo: dict[str, float] = {}
        self.spec_refl: set[str] = set()
        self.k = 0
        self._tex_mean: dict[str, float] = {}

    def texture(self, name: str, img: np.ndarray) -> None:
        """A 2D texture from an image; its mean brightness feeds the albedo of its materials."""
        self.texture_png(name, tx.encode_png(img), float(img.mean() / 255.0))

    def texture_png(self, name: str, png: bytes, mean: float) -> None:
        """A 2D texture from PNG bytes already encoded (cached textures skip the encoder)."""
        self.assets[f"{name}.png"] = png
        self.tex.append(f'<texture name="{name}" type="2d" file="{name}.png"/>')
        self._tex_mean[name] = mean

    def material(self, name: str, *, texture: str | None = None, rgba=(1, 1, 1, 1),
                 repeat: tuple[float, float] | None = None, uniform: bool = False,
                 reflectance: float = 0.0, emission: float = 0.0, specular: float = 0.2,
                 shininess: float = 0.3, tags: int = 0) -> str:
        """A material; its tags, albedo and reflectance pass on to every geom that uses it."""
        attrs = [f'name="{name}"', f'rgba="{" ".join(f"{c:.3f}" for c in rgba)}"',
                 f'reflectance="{reflectance}"', f'emission="{emission}"',
                 f'specular="{specular}"', f'shininess="{shininess}"']
        alb = float(np.mean(rgba[:3]))
        if texture is not None:
            attrs.append(f'texture="{texture}"')
            alb *= self._tex_mean[texture]
            if repeat is not None:
                attrs.append(f'texrepeat="{repeat[0]:.4f} {repeat[1]:.4f}"')
            if uniform:
                attrs.append('texuniform="true"')
        self.mat.append(f"<material {' '.join(attrs)}/>")
        self.mat_albedo[name] = alb
        if reflectance > 0:
            self.mat_refl.add(name)
        self.mat_tags[name] = tags
        return name

    def geom(self, prefix: str, gtype: str, pos, size, *, mat: str | None = None,
             rgba=None, euler=None, tags: int = 0, albedo: float | None = None,
             reflective: bool = False, target: list[str] | None = None) -> str:
        """A visual-only geom named prefix + counter, into the world or into `target`."""
        name = f"{prefix}{self.k}"
        self.k += 1
        a = [f'name="{name}"', f'type="{gtype}"', f'pos="{pos[0]:.3f} {pos[1]:.3f} {pos[2]:.3f}"',
             f'size="{" ".join(f"{s:.3f}" for s in size)}"', 'contype="0" conaffinity="0"']
        if mat is not None:
            a.append(f'material="{mat}"')
            tags |= self.mat_tags[mat]
            albedo = self.mat_albedo[mat] if albedo is None else albedo
            reflective = reflective or mat in self.mat_refl
        if rgba is not None:
            a.append(f'rgba="{" ".join(f"{c:.3f}" for c in rgba)}"')
            if albedo is None:
                albedo = float(np.mean(rgba[:3]))
        if euler is not None:
            a.append(f'euler="{euler[0]:.4f} {euler[1]:.4f} {euler[2]:.4f}"')
        (self.world if target is None else target).append(f"<geom {' '.join(a)}/>")
        if tags:
            self.spec_tags[name] = tags
        self.spec_albedo[name] = 0.5 if albedo is None else albedo
        if reflective:
            self.spec_refl.add(name)
        return name


def mocap_body(name: str, geoms: Sequence[str]) -> str:
    """A mocap body: moved by the session every frame, never simulated."""
    return f'<body name="{name}" mocap="true">{"".join(geoms)}</body>'


def vec(a: np.ndarray) -> str:
    """A vector attribute at 4 decimals (light positions and directions)."""
    return " ".join(f"{float(x):.4f}" for x in a)
