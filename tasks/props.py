"""Composer entities around the MJCF models in ``mjcf/``: one class a model, no task logic."""

from __future__ import annotations

from dm_control import composer, mjcf

from modsoccer.world.assets import mjcf_path


class _ModelEntity(composer.Entity):
    """An entity whose MJCF comes from one file of ``mjcf/``."""

    _MODEL: str = ""

    def _build(self, name: str | None = None) -> None:
        self._mjcf_root = mjcf.from_path(str(mjcf_path(self._MODEL)))
        if name:
            self._mjcf_root.model = name

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        """The entity's MJCF root."""
        return self._mjcf_root


class Field(composer.Arena):
    """The carpet, lines and walls; the root model of every task (it holds the options)."""

    def _build(self, name: str = "field") -> None:
        super()._build(name=name, xml_path=str(mjcf_path("field")))

    @property
    def overview(self) -> mjcf.Element:
        """The camera that sees the whole field, for videos."""
        return self._mjcf_root.find("camera", "overview")

    def goal_site(self, which: str) -> mjcf.Element:
        """The site a goal is attached at: ``"target_goal"`` or ``"own_goal"``."""
        return self._mjcf_root.find("site", which)


class Car(_ModelEntity):
    """The learning robot: a 4-wheel-steered car with a tilted camera."""

    _MODEL = "car"

    def _build(self, name: str | None = "car") -> None:
        super()._build(name)
        root = self._mjcf_root
        self.camera = root.find("camera", "eye")
        self.steer_actuators = [
            root.find("actuator", f"{w}_steer") for w in ("front_left", "front_right")
        ] + [root.find("actuator", f"{w}_steer") for w in ("rear_left", "rear_right")]
        self.drive_actuators = [
            root.find("actuator", f"{w}_drive")
            for w in ("front_left", "front_right", "rear_left", "rear_right")
        ]
        wheel = root.find("geom", "front_left_wheel_collision")
        self.wheel_radius = float(
            (wheel.size if wheel.size is not None else wheel.dclass.geom.size)[0]
        )


class Ball(_ModelEntity):
    """The red ball."""

    _MODEL = "ball"

    def _build(self, name: str | None = "ball") -> None:
        super()._build(name)
        self.geom = self._mjcf_root.find("geom", "ball")
        self.radius = float(self.geom.size[0])


class Goal(_ModelEntity):
    """A goal; ``target=False`` paints it the colour the extractor ignores."""

    _MODEL = "goal"

    def _build(self, name: str | None = "goal", target: bool = True) -> None:
        super()._build(name)
        self.target = target
        root = self._mjcf_root
        if not target:
            own = root.asset.find("material", "own_goal")
            for geom in root.find_all("geom"):
                geom.material = own
        self.mouth = root.find("site", "mouth")


class Keeper(_ModelEntity):
    """The yellow keeper robot, driven as a unicycle on planar joints."""

    _MODEL = "keeper"

    def _build(self, name: str | None = "keeper") -> None:
        super()._build(name)
        root = self._mjcf_root
        self.joints = [root.find("joint", n) for n in ("x", "y", "yaw")]
        self.actuators = [root.find("actuator", n) for n in ("x", "y", "yaw")]
        self.camera = root.find("camera", "eye")
