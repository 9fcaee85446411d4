"""The COCO label map of the TF-OD models: 91 ids, 0 = background, 11 ids unused.

Index ``k`` of :data:`COCO_LABELS_91` is the name of COCO category id ``k`` (``"???"`` for the
background and the ids COCO 2017 does not use), exactly the TF.js ``coco-ssd`` class list.
Labels are matched case-insensitively everywhere (:func:`label_key`).
"""

from __future__ import annotations

UNUSED = "???"

COCO_LABELS_91: tuple[str, ...] = (
    UNUSED, "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck",
    "boat", "traffic light", "fire hydrant", UNUSED, "stop sign", "parking meter", "bench",
    "bird", "cat", "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe",
    UNUSED, "backpack", "umbrella", UNUSED, UNUSED, "handbag", "tie", "suitcase", "frisbee",
    "skis", "snowboard", "sports ball", "kite", "baseball bat", "baseball glove", "skateboard",
    "surfboard", "tennis racket", "bottle", UNUSED, "wine glass", "cup", "fork", "knife",
    "spoon", "bowl", "banana", "apple", "sandwich", "orange", "broccoli", "carrot", "hot dog",
    "pizza", "donut", "cake", "chair", "couch", "potted plant", "bed", UNUSED, "dining table",
    UNUSED, UNUSED, "toilet", UNUSED, "tv", "laptop", "mouse", "remote", "keyboard",
    "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", UNUSED, "book",
    "clock", "vase", "scissors", "teddy bear", "hair drier", "toothbrush",
)  # fmt: skip

COCO_ID_BY_NAME: dict[str, int] = {n: i for i, n in enumerate(COCO_LABELS_91) if n != UNUSED}


def label_key(name: str) -> str:
    """The form in which class labels are compared: ``"Cup"``, ``" CUP"`` and ``"cup"`` are one
    class (case-folded, surrounding spaces dropped). Labels are still stored and shown as the
    detector spells them."""
    return str(name).strip().casefold()


def same_label(a: str | None, b: str | None) -> bool:
    """Whether two class labels name the same class (:func:`label_key`); None matches nothing."""
    return a is not None and b is not None and label_key(a) == label_key(b)


_COCO_ID_BY_KEY: dict[str, int] = {label_key(n): i for n, i in COCO_ID_BY_NAME.items()}


def coco_id(name: str) -> int:
    """COCO category id of ``name`` (e.g. ``"cup"`` or ``"Cup"`` → 47), or -1 if it is not a
    COCO class."""
    return _COCO_ID_BY_KEY.get(label_key(name), -1)
