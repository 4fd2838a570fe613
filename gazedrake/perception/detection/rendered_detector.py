"""The rendered detector: the right camera's label image, read once the
gaze has settled (blobs cut by the image border and by the arms, as
rendered; ``detection.detect_entities``)."""

from pydrake.common.value import Value
from pydrake.lcm import DrakeLcm
from pydrake.systems.sensors import ApplyCameraConfig, ImageLabel16I

from gazedrake.perception.detection.fixation_reader import DetectorKind, DiagramSite, FixationReader
from gazedrake.perception.detection.label_blobs import detect_entities


class RenderedDetector(FixationReader):
    """Once the gaze has settled on a new fixation, renders the label image
    (the only time the camera renders) and records the entities in view.

    .. pydrake_system::

        name: RenderedDetector
        input_ports:
        - label_image
        - gaze_state
        - head_positions
        output_ports:
        - detections
        - log_records
        - next_update_time

    ``log_records``: the latest ``fixation`` read
    (``gazedrake.log_records``). ``next_update_time``: when the gaze on a
    fixation not yet read settles.
    """

    def __init__(self, *, label_to_entity):
        super().__init__()
        self._labels = dict(label_to_entity)
        self._image = self.DeclareAbstractInputPort(
            "label_image", Value(ImageLabel16I()))
        self._DeclareFixationReading()
        self._DeclareOutputs()

    def _detect(self, context, head) -> tuple:
        labels = self._image.Eval(context).data[:, :, 0]
        return detect_entities(labels, self._labels)


_NULL_LCM = DrakeLcm("memq://null")


def _add_camera(site: DiagramSite):
    """The right-eye RgbdSensor. Its LCM interface is the null URL, so no
    image publisher is added and nothing leaves the diagram."""
    scenario, scene = site.scenario, site.scene
    ApplyCameraConfig(config=scenario.camera, builder=site.builder,
                      plant=scene.plant, scene_graph=scene.scene_graph,
                      lcm=_NULL_LCM)
    return site.builder.GetSubsystemByName(f"rgbd_sensor_{scenario.camera.name}")


def _add_to_diagram(site: DiagramSite) -> RenderedDetector:
    camera = _add_camera(site)
    detector = site.builder.AddNamedSystem("detector", RenderedDetector(
        label_to_entity=site.scene.label_to_entity))
    site.builder.Connect(camera.GetOutputPort("label_image"),
                         detector.GetInputPort("label_image"))
    return detector


def _read_sweep_image(rig, q_head, object_ids, object_centres, intrinsics) -> tuple:
    """The posed rig's label image, rendered and read."""
    return detect_entities(rig.label_image(), rig.scene.label_to_entity)


DETECTOR = DetectorKind(
    name="rendered",
    description="the camera's rendered label image, blobs cut by the border and by the arms",
    model_field="model_file",
    add_to_diagram=_add_to_diagram,
    read_sweep_image=_read_sweep_image)
