"""detect: the SSDLite-MobileNetV2 COCO detector (torch port of the TF-OD model) and its tools.

- :mod:`~ecgrasp.detect.mobilenet_ssdlite`: the network; :mod:`~ecgrasp.detect.anchors`,
  :mod:`~ecgrasp.detect.box_coder`, :mod:`~ecgrasp.detect.postprocess`: SSD anchors, box coding,
  best class + per-class NMS; :mod:`~ecgrasp.detect.labels`: COCO label map;
- :mod:`~ecgrasp.detect.detector`: :func:`load_detector` → :class:`Detector` (torch / opencv);
- :mod:`~ecgrasp.detect.roi`: where to look (whole frame, table crop, tiles);
- :mod:`~ecgrasp.detect.convert_tfjs`, :mod:`~ecgrasp.detect.checkpoint`,
  :mod:`~ecgrasp.detect.onnx_export`: weights conversion, files, ONNX export.

Importing this package imports neither torch nor cv2.
"""
