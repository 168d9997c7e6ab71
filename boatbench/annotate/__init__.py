"""The yaw annotation tool: ``boatbench annotate serve`` (a local web tool) and ``annotate box``.

* :mod:`~boatbench.annotate.images` reads frames (one clear error for a file that is not an image);
* :mod:`~boatbench.annotate.clickbox` turns a click on a boat into a box (GrabCut on CPU, with the
  sea as background), :mod:`~boatbench.annotate.sam` does it with a Segment Anything checkpoint;
* :mod:`~boatbench.annotate.carry` carries a box to later frames with an OpenCV tracker;
* :mod:`~boatbench.annotate.stern_bow` turns stern and bow clicks into boatbench's yaw through
  :mod:`boatbench.camera`, and draws a yaw back into the image as an arrow;
* :mod:`~boatbench.annotate.session` holds the labels (keyframes per track, undo, interpolation
  through :mod:`boatbench.dataset.interpolate`) and writes COCO-video;
* :mod:`~boatbench.annotate.app` is the FastAPI application (Jinja page, JSON API, no CDN).

OpenCV (and torch for SAM) is imported only inside these modules, never on the scoring path.
"""
