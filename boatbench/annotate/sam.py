"""Click-to-box with a Segment Anything checkpoint (the ``segment-anything`` package, optional).

The checkpoint is a file the user downloaded (``sam_vit_h_4b8939.pth``, ``sam_vit_l_0b3195.pth``
or ``sam_vit_b_01ec64.pth``). Its variant is read from the image encoder's width (768 ViT-B,
1024 ViT-L, 1280 ViT-H) before the package is imported, so a file of another model (a boatbench
baseline, a SAM 2 checkpoint, anything else) gets one clear error line. The click is a positive
point prompt; of SAM's three masks the one it scores highest gives the box (pixels, ``[x, y, w, h]``).
The image embedding is computed once per frame and kept for the next clicks on that frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from boatbench.errors import InputError

#: Image-encoder width -> ``segment_anything.sam_model_registry`` key.
SAM_VARIANTS = {768: "vit_b", 1024: "vit_l", 1280: "vit_h"}
_POS_EMBED = "image_encoder.pos_embed"


def read_sam_state(path) -> tuple[str, dict]:
    """The variant and state dict of a SAM checkpoint file (InputError for any other file)."""
    path = Path(path)
    label = str(path)
    if not path.is_file():
        raise InputError("no such file" if not path.exists() else "expected a checkpoint file, got a folder",
                         file=label, pointer="--sam-checkpoint")
    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:     # torch raises pickle, zip and runtime errors alike for a bad file
        raise InputError(f"not a PyTorch checkpoint ({type(exc).__name__})", file=label,
                         pointer="--sam-checkpoint") from None
    if isinstance(state, dict) and isinstance(state.get("model"), dict) and any(
            str(k).startswith("image_encoder.trunk") for k in state["model"]):
        raise InputError("a SAM 2 checkpoint: this version reads Segment Anything (v1) checkpoints "
                         "(ViT-B, ViT-L, ViT-H)", file=label, pointer="--sam-checkpoint")
    pos = state.get(_POS_EMBED) if isinstance(state, dict) else None
    shape = tuple(getattr(pos, "shape", ()))
    if len(shape) != 4 or shape[-1] not in SAM_VARIANTS:
        what = "no image_encoder.pos_embed" if pos is None else f"image_encoder.pos_embed of shape {list(shape)}"
        raise InputError(f"not a Segment Anything checkpoint ({what}; expected the state dict of "
                         "sam_vit_b, sam_vit_l or sam_vit_h)", file=label, pointer="--sam-checkpoint")
    return SAM_VARIANTS[shape[-1]], state


def _segment_anything():
    try:
        import segment_anything
    except Exception as exc:      # absent, or its own imports (torchvision) broken
        raise InputError("--sam-checkpoint needs the segment-anything package (pip install "
                         f"'boatbench[sam]'): {type(exc).__name__}: {str(exc)[:120]}",
                         pointer="--sam-checkpoint") from None
    return segment_anything


class SamBoxer:
    """Boxes from SAM masks; ``box(image, x, y, key)`` re-embeds only when ``key`` (a frame) changes."""

    def __init__(self, checkpoint):
        variant, state = read_sam_state(checkpoint)
        sa = _segment_anything()
        model = sa.sam_model_registry[variant](checkpoint=None)
        try:
            model.load_state_dict(state, strict=True)
        except RuntimeError as exc:
            raise InputError(f"the checkpoint does not fit SAM {variant}: {str(exc).splitlines()[0][:160]}",
                             file=str(checkpoint), pointer="--sam-checkpoint") from None
        model.eval()
        self.variant = variant
        self._predictor = sa.SamPredictor(model)
        self._key = None

    def box(self, image: np.ndarray, x: float, y: float, key=None) -> list[float]:
        import torch

        from boatbench.annotate.clickbox import fallback_box

        with torch.inference_mode():
            if key is None or key != self._key:
                self._predictor.set_image(np.ascontiguousarray(image), image_format="RGB")
                self._key = key
            masks, scores, _ = self._predictor.predict(point_coords=np.array([[x, y]], np.float32),
                                                       point_labels=np.array([1]), multimask_output=True)
        m = masks[int(np.argmax(scores))]
        if not m.any():
            return fallback_box(x, y, image.shape[1], image.shape[0])
        ys, xs = np.nonzero(m)
        return [float(xs.min()), float(ys.min()), float(xs.max() + 1 - xs.min()), float(ys.max() + 1 - ys.min())]
