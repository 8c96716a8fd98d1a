"""The lab's page and its server: trame (vuetify 3 controls, trame-rca image views) over
:class:`~shadelab.lab.frames.LabView`.

Controls are generated from :data:`shadelab.brdf.spec.PARAMS`: one per parameter of the chosen model,
with the defaults and ranges ``from_spec`` validates. Every change is checked by building the BRDF
with ``from_spec`` before it reaches the renderer; a refused value leaves the view as it was and shows
``from_spec``'s message in the page. The server reads no file but the scene it was started with;
images and scene files go to the browser as downloads.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import os
import threading
import time

import numpy as np

from ..errors import ShadelabError
from .state import (
    INTEGRATORS,
    SHADINGS,
    TERMS,
    LabState,
    initial_state,
    light_angles,
    scene_for,
    scene_toml,
)

DOWNLOADS = (("PNG", "png", "image/png"), ("EXR", "exr", "image/x-exr"), ("scene TOML", "toml", "text/plain"))
RESOLUTIONS = (64, 128, 256, 384, 512, 768, 1024)
FRESNEL_AS_GIVEN = "(as given)"
CHARTS_DELAY_S = 0.25


ANISOTROPIC_ALPHAS = ("alpha_u", "alpha_v")


def _alpha_default(params) -> float:
    """The isotropic alpha's default among a model's ``params`` (where alpha_u and alpha_v start)."""
    return next((p.default for p in params if p.name == "alpha"), 0.5)


def _light_var(j: int, angle: str) -> str:
    """The page's state variable of light j's ``angle`` ("azimuth" or "elevation", degrees)."""
    return f"light_{j}_{angle}"


def movable_lights(scene) -> list[int]:
    """Indices of the scene's lights that the page can move (all but ambient light)."""
    return [j for j, light in enumerate(scene.lights) if light.kind != "ambient"]


def _var(model: str, key: str, channel: int | None = None) -> str:
    """The page's state variable of a parameter: ``p_<model>_<key>[_<channel>]``."""
    name = f"p_{model}_{key}".replace("-", "_")
    return name if channel is None else f"{name}_{channel}"


def lab_models() -> list[str]:
    """Models the page offers (``measured`` needs a file, which only the command line may name)."""
    from ..brdf.spec import PARAMS

    return [m for m in PARAMS if m != "measured"]


def lab_presets() -> list[str]:
    from ..brdf.presets import PRESETS

    return sorted({p.name for p in PRESETS.values()})


class Lab:
    """One lab server: the scene, the state, the views and the page."""

    def __init__(self, scene, server, side_by_side: bool = True):
        from ..brdf.spec import COMMON_PARAMS, PARAMS

        self.scene = scene
        self.server = server
        self.state0 = initial_state(scene)
        self.params = PARAMS
        self.common = COMMON_PARAMS
        self.fresnel_given: dict[str, object] = {}
        self.views: dict[str, object] = {}
        self._charts_cond = threading.Condition()
        self._charts_pending = None
        self._charts_thread = None
        self._build_state()

    # ------------------------------------------------------------ page state
    def _build_state(self) -> None:
        s = self.server.state
        s.materials = [m for m in self.state0.specs]
        s.material = s.materials[0]
        s.models = lab_models() + lab_presets()
        s.presets = lab_presets()
        s.model = self.state0.specs[s.material]["brdf"]
        s.integrators = list(INTEGRATORS)
        s.shadings = list(SHADINGS)
        s.integrator = self.state0.integrator
        s.shading = self.state0.shading
        s.resolutions = sorted(set(RESOLUTIONS) | {self.state0.resolution[0]})
        s.resolution = self.state0.resolution[0]
        for term in TERMS:
            s[f"term_{term}"] = True
        for j, (azimuth, elevation) in enumerate(light_angles(self.scene)):
            s[_light_var(j, "azimuth")], s[_light_var(j, "elevation")] = azimuth, elevation
        s.compare = "none"
        s.compare_model = "gold"
        s.theta_i = 45.0
        s.error = ""
        s.notice = ""
        s.frame_text = ""
        s.frame_spp = 0
        s.frame_version = 0
        s.frame_lossless = False
        s.frame_current = False
        s.side_text = ""
        s.spec_text = ""
        s.chart_lobe = s.chart_albedo = s.chart_fresnel = ""
        s.verdict_reciprocity = s.verdict_energy = ""
        for model, params in self.params.items():
            for p in params + self.common:
                if p.kind == "rgb":
                    d = 0.5 if p.default is None else float(np.asarray(p.default, float).ravel()[0])
                    for c in range(3):
                        s[_var(model, p.name, c)] = d
                elif p.kind == "number":
                    s[_var(model, p.name)] = p.default if p.default is not None else _alpha_default(params)
                elif p.kind in ("flag", "choice"):
                    s[_var(model, p.name)] = p.default
                elif p.kind == "fresnel":
                    s[_var(model, p.name)] = FRESNEL_AS_GIVEN
            s[_var(model, "use_ka")] = False
            s[_var(model, "anisotropic")] = False
        self._load_controls(self.state0.specs[s.material])

    def _load_controls(self, spec: dict) -> None:
        """Set the page's controls of ``spec``'s model to ``spec``'s values (defaults elsewhere)."""
        from ..brdf.spec import ALIASES, _resolve

        s = self.server.state
        plain = _resolve(spec)
        model = ALIASES.get(plain["brdf"], plain["brdf"])
        for p in self.params[model] + self.common:
            value = plain.get(p.name, p.default)
            if p.kind == "rgb":
                if p.name == "ka":
                    s[_var(model, "use_ka")] = "ka" in plain
                if value is None:
                    continue
                rgb = np.broadcast_to(np.asarray(value, float), (3,))
                for c in range(3):
                    s[_var(model, p.name, c)] = float(rgb[c])
            elif p.kind == "fresnel":
                self.fresnel_given[model] = value
                s[_var(model, p.name)] = FRESNEL_AS_GIVEN
            elif p.kind in ("number", "flag", "choice") and value is not None:
                s[_var(model, p.name)] = value
        if any(p.name == "alpha_u" for p in self.params[model]):
            anisotropic = "alpha_u" in plain or "alpha_v" in plain
            s[_var(model, "anisotropic")] = anisotropic
            if not anisotropic:  # the two sliders start where the isotropic alpha is
                s[_var(model, "alpha_u")] = s[_var(model, "alpha_v")] = s[_var(model, "alpha")]
        s.model = model
        s.spec_text = json.dumps(self._spec_from_controls(model))

    def _spec_from_controls(self, model: str) -> dict:
        s = self.server.state
        spec = {"brdf": model}
        for p in self.params[model] + self.common:
            if p.kind == "rgb":
                if p.name == "ka" and not s[_var(model, "use_ka")]:
                    continue
                spec[p.name] = [s[_var(model, p.name, c)] for c in range(3)]
            elif p.kind == "number":
                anisotropic = bool(s[_var(model, "anisotropic")])
                if (p.name in ANISOTROPIC_ALPHAS and not anisotropic) or (p.name == "alpha" and anisotropic):
                    continue  # either alpha or alpha_u + alpha_v, as the anisotropic switch says
                spec[p.name] = s[_var(model, p.name)]
            elif p.kind in ("flag", "choice"):
                spec[p.name] = s[_var(model, p.name)]
            elif p.kind == "fresnel":
                choice = s[_var(model, p.name)]
                if choice == FRESNEL_AS_GIVEN:
                    if self.fresnel_given.get(model) is not None:
                        spec[p.name] = self.fresnel_given[model]
                elif choice == "none":
                    spec[p.name] = {"type": "none"}
                else:
                    spec[p.name] = choice
        return spec

    # -------------------------------------------------------------- changes
    def refuse(self, message: str) -> None:
        self.server.state.error = message

    def apply(self, spec: dict | None = None, moving: bool = False, **changes) -> bool:
        """Validate and show a new material spec and/or state fields; False (and a message) if refused."""
        from ..brdf import from_spec

        s = self.server.state
        if "main" not in self.views:
            return False  # the page's first state, before the server is ready
        view = self.views["main"]
        state, _ = view.current()
        try:
            if spec is not None:
                base_dir = os.path.dirname(self.scene.path) if self.scene.path else None
                brdf = from_spec(spec, base_dir=base_dir)
                changes["specs"] = {**state.specs, s.material: spec}
            new = dataclasses.replace(state, **changes)
            scene_for(self.scene, new, width=8, height=8)  # every check the renderer would make
        except (ShadelabError, ValueError, TypeError) as e:
            self.refuse(str(e))
            return False
        s.error = ""
        view.set_state(new, moving=moving)
        if spec is not None:
            s.spec_text = json.dumps(spec)
            self.update_charts(brdf)
        self._update_side(new)
        return True

    def _update_side(self, state: LabState) -> None:
        side = self.views.get("side")
        if side is None:
            return
        s = self.server.state
        other = state
        if s.compare == "material":
            try:
                from ..brdf.spec import _resolve

                spec = _resolve(s.compare_model)
                other = dataclasses.replace(state, specs={**state.specs, s.material: spec})
            except ShadelabError as e:
                self.refuse(str(e))
                return
            side.fixed_integrator = None
        elif s.compare == "path":
            side.fixed_integrator = "path" if state.integrator == "raster" else "raster"
        side.set_state(other)

    def update_charts(self, brdf) -> None:
        """Recompute the analysis charts of ``brdf`` on the charts thread, ``CHARTS_DELAY_S`` later (the
        frame goes first); only the newest request is drawn."""
        theta = float(self.server.state.theta_i)
        with self._charts_cond:
            self._charts_pending = (brdf, theta, asyncio.get_event_loop())
            self._charts_cond.notify()
        if self._charts_thread is None:
            self._charts_thread = threading.Thread(target=self._charts_worker, name="lab-charts", daemon=True)
            self._charts_thread.start()

    def _charts_worker(self) -> None:
        from .charts import charts_for

        while True:
            with self._charts_cond:
                while self._charts_pending is None:
                    self._charts_cond.wait()
            time.sleep(CHARTS_DELAY_S)
            with self._charts_cond:
                (brdf, theta, loop), self._charts_pending = self._charts_pending, None
            try:
                charts = charts_for(brdf, theta)
            except Exception as e:  # noqa: BLE001 - the charts must never stop the server
                loop.call_soon_threadsafe(self._set_charts_error, f"analysis failed: {e}")
                continue
            loop.call_soon_threadsafe(self._set_charts, charts)

    def _set_charts(self, charts) -> None:
        with self.server.state as s:
            s.chart_lobe = charts.lobe
            s.chart_albedo = charts.albedo
            s.chart_fresnel = charts.fresnel or ""
            s.verdict_reciprocity = charts.reciprocity
            s.verdict_energy = charts.energy

    def _set_charts_error(self, message: str) -> None:
        with self.server.state as s:
            s.verdict_energy = message

    def on_frame(self, name: str, frame) -> None:
        with self.server.state as s:
            s.notice = ""
            if name == "main":
                s.frame_spp = frame.spp
                s.frame_version = frame.version
                s.frame_lossless = frame.lossless
                s.frame_current = frame.version == self.views["main"].current()[1]
                h, w = frame.image.shape[:2]
                s.frame_text = (
                    f"{frame.integrator}: {w} x {h}, {frame.spp} spp"
                    f"{'' if frame.lossless else ' (moving)'}, last {1000 * frame.seconds:.0f} ms"
                )
            else:
                s.side_text = f"{frame.integrator}: {frame.spp} spp"

    def on_error(self, message: str, notice: bool = False) -> None:
        with self.server.state as s:
            if notice:
                s.notice = message
            else:
                s.error = message

    # ---------------------------------------------------------------- export
    def export(self, kind: str):
        """The current frame as PNG / EXR bytes, or the state as scene TOML text."""
        frame = self.views["main"].last_frame
        if kind == "toml":
            state, _ = self.views["main"].current()
            if state.integrator != "raster" and frame is not None:
                state = dataclasses.replace(state, spp=int(frame.spp))
            return scene_toml(self.scene, state)
        if frame is None:
            self.refuse("no frame yet")
            return None
        from ..image import encode_image

        return self.server.protocol.addAttachment(encode_image(frame.image, f".{kind}"))


def build(scene, server, side_by_side: bool = True) -> Lab:
    """Create the lab's page on ``server`` (a trame server, vue3 client) for ``scene``."""
    from trame.ui.vuetify3 import VAppLayout
    from trame.widgets import html, rca
    from trame.widgets import vuetify3 as v

    lab = Lab(scene, server, side_by_side)
    s, ctrl = server.state, server.controller

    @ctrl.add("on_server_ready")
    def _views(**_):
        from trame_rca.utils import RcaViewAdapter

        from .frames import LabView

        main = LabView(scene, lab.state0, lambda f: lab.on_frame("main", f), lab.on_error)
        lab.views["main"] = main
        main_area.add_view_handler(RcaViewAdapter(main, "main", scheduler=main))
        if side_by_side:
            side = LabView(scene, lab.state0, lambda f: lab.on_frame("side", f), lab.on_error)
            lab.views["side"] = side
            side_area.add_view_handler(RcaViewAdapter(side, "side", scheduler=side))
            side.set_paused(True)  # until a comparison is chosen
        from ..brdf import from_spec

        lab.update_charts(from_spec(lab.state0.specs[s.material], base_dir=_base_dir(scene)))

    @ctrl.add("on_client_connected")
    def _resend(**_):
        # A page that connects after a frame was pushed has none yet: send the last ones again once its
        # image areas have subscribed to the stream.
        loop = asyncio.get_event_loop()
        for delay in (0.3, 1.0, 2.5):
            for view in lab.views.values():
                loop.call_later(delay, view.resend)

    @ctrl.add("on_server_bind")
    def _launcher_route(wslink_server, **_):
        # The page first asks a launcher at POST paraview/ for its websocket's address (the key
        # wslink reads); answering it here (this server is that websocket) spares a failed request.
        from aiohttp import web

        async def websocket_address(_request):
            return web.json_response({"sessionURL": "ws://USE_HOST/ws"})

        wslink_server.app.add_routes([web.post("/paraview/", websocket_address)])

    @ctrl.trigger("lab_export")
    def _export(kind):
        if kind not in ("png", "exr", "toml"):
            lab.refuse(f"export {kind!r}: expected png, exr or toml")
            return None
        try:
            return lab.export(kind)
        except ShadelabError as e:
            lab.refuse(str(e))
            return None

    @ctrl.trigger("lab_apply_spec")
    def _apply_spec(text):
        try:
            spec = json.loads(text)
        except (TypeError, json.JSONDecodeError) as e:
            lab.refuse(f"material spec: not valid JSON ({getattr(e, 'msg', e)})")
            return
        if not isinstance(spec, dict):
            lab.refuse(f'material spec {text!r}: expected a JSON object such as {{"brdf": "lambert"}}')
            return
        if lab.apply(spec=spec):
            lab._load_controls(spec)

    @s.change("model")
    def _model(model, **_):
        if model in lab_presets():
            from ..brdf.presets import material_spec

            spec = material_spec(model)
            if lab.apply(spec=spec):
                lab._load_controls(spec)
            return
        if model not in lab.params:
            lab.refuse(f"brdf = {model!r}: unknown model; known: {', '.join(lab_models())}")
            return
        lab.apply(spec=lab._spec_from_controls(model))

    param_vars = []
    for model, params in lab.params.items():
        for p in params + lab.common:
            if p.kind == "rgb":
                param_vars += [_var(model, p.name, c) for c in range(3)]
            else:
                param_vars.append(_var(model, p.name))
        param_vars += [_var(model, "use_ka"), _var(model, "anisotropic")]

    @s.change(*param_vars)
    def _params(**_):
        model = s.model
        if model not in lab.params:
            return
        spec = lab._spec_from_controls(model)
        state, _v = lab.views["main"].current() if "main" in lab.views else (None, 0)
        if state is None or state.specs.get(s.material) == spec:
            return
        if not lab.apply(spec=spec, moving=True):  # a slider moves: a quick frame, then the full one
            message = s.error
            lab._load_controls(state.specs[s.material])  # the controls show what is rendered
            s.error = message

    light_vars = [_light_var(j, a) for j in movable_lights(scene) for a in ("azimuth", "elevation")]

    @s.change(*light_vars)
    def _lights(**_):
        if "main" not in lab.views:
            return
        angles = list(light_angles(scene))
        for j in movable_lights(scene):
            try:
                angles[j] = (float(s[_light_var(j, "azimuth")]), float(s[_light_var(j, "elevation")]))
            except (TypeError, ValueError):
                lab.refuse(f"light {j}: angles must be numbers of degrees")
                return
        lab.apply(moving=True, light_angles=tuple(angles))

    @s.change("material")
    def _material(material, **_):
        if "main" not in lab.views:
            return
        state, _ = lab.views["main"].current()
        if material not in state.specs:
            lab.refuse(f"material {material!r}: not in the scene; materials: {', '.join(state.specs)}")
            return
        lab._load_controls(state.specs[material])

    @s.change("integrator", "shading", "resolution", "term_ambient", "term_diffuse", "term_specular")
    def _render_settings(integrator, shading, resolution, **kw):
        if "main" not in lab.views:
            return
        if integrator not in INTEGRATORS:
            lab.refuse(f"integrator = {integrator!r}: expected one of {', '.join(INTEGRATORS)}")
            return
        if shading not in SHADINGS:
            lab.refuse(f"shading = {shading!r}: expected one of {', '.join(SHADINGS)}")
            return
        try:
            size = int(resolution)
        except (TypeError, ValueError):
            lab.refuse(f"resolution = {resolution!r}: expected a whole number of pixels")
            return
        if not 8 <= size <= 4096:
            lab.refuse(f"resolution = {resolution!r}: must be in [8, 4096]")
            return
        w0, h0 = lab.state0.resolution
        terms = tuple(t for t in TERMS if s[f"term_{t}"])
        lab.apply(
            integrator=integrator,
            shading=shading,
            resolution=(size, max(1, round(size * h0 / w0))),
            terms=terms,
        )

    @s.change("compare", "compare_model")
    def _compare(compare, **_):
        side = lab.views.get("side")
        if side is None:
            return
        if compare not in ("none", "material", "path"):
            lab.refuse(f"compare = {compare!r}: expected none, material or path")
            return
        side.set_paused(compare == "none")
        if compare == "none":
            return
        lab._update_side(lab.views["main"].current()[0])

    @s.change("theta_i")
    def _theta(theta_i, **_):
        try:
            theta = float(theta_i)
        except (TypeError, ValueError):
            lab.refuse(f"incidence angle = {theta_i!r}: expected a number of degrees")
            return
        if not 0.0 <= theta <= 89.0:
            lab.refuse(f"incidence angle = {theta_i!r}: must be in [0, 89] degrees")
            return
        from ..brdf import from_spec

        if "main" not in lab.views:
            return
        state, _ = lab.views["main"].current()
        lab.update_charts(from_spec(state.specs[s.material], base_dir=_base_dir(scene)))

    s.trame__title = "shadelab lab"
    w0, h0 = lab.state0.resolution
    view_style = f"position: relative; width: 100%; aspect-ratio: {w0} / {h0}; background: #222;"
    with VAppLayout(server, fill_height=True) as layout:
        with v.VContainer(fluid=True, classes="pa-2"):
            with v.VRow(dense=True):
                with v.VCol(cols=3, classes="lab-controls"):
                    _controls(v, lab)
                with v.VCol(cols=6):
                    v.VAlert(
                        v_if="notice",
                        text=("notice",),
                        type="info",
                        density="compact",
                        classes="lab-notice mb-2",
                    )
                    v.VAlert(
                        v_if="error",
                        text=("error",),
                        type="error",
                        density="compact",
                        classes="lab-error mb-2",
                        closable=True,
                    )
                    with v.VRow(dense=True):
                        with v.VCol(cols=("compare === 'none' ? 12 : 6",)):
                            with html.Div(classes="lab-view", style=view_style):
                                main_area = rca.RemoteControlledArea(name="main", display="image")
                            html.Div("{{ frame_text }}", classes="lab-frame-text text-caption")
                        with v.VCol(cols=6, v_show="compare !== 'none'"):
                            with html.Div(classes="lab-side", style=view_style):
                                side_area = rca.RemoteControlledArea(name="side", display="image")
                            html.Div("{{ side_text }}", classes="lab-side-text text-caption")
                    with v.VRow(dense=True, classes="mt-2"):
                        for label, kind, mime in DOWNLOADS:
                            v.VBtn(label, classes=f"lab-save-{kind} mr-2", click=_download(kind, mime))
                with v.VCol(cols=3, classes="lab-charts"):
                    v.VSlider(
                        v_model=("theta_i",),
                        min=0,
                        max=89,
                        step=1,
                        label="theta_i",
                        thumb_label=True,
                        density="compact",
                        hide_details=True,
                    )
                    html.Div(v_html=("chart_lobe",), classes="lab-chart-lobe")
                    html.Div(v_html=("chart_albedo",), classes="lab-chart-albedo")
                    html.Div(v_html=("chart_fresnel",), classes="lab-chart-fresnel")
                    html.Div("{{ verdict_reciprocity }}", classes="lab-verdict-reciprocity text-caption")
                    html.Div("{{ verdict_energy }}", classes="lab-verdict-energy text-caption")
    lab.layout = layout
    return lab


def _download(kind: str, mime: str) -> str:
    return f"utils.download('shadelab-lab.{kind}', trigger('lab_export', ['{kind}']), '{mime}')"


def _base_dir(scene):
    return os.path.dirname(scene.path) if scene.path else None


def _controls(v, lab: Lab) -> None:
    """The control column: view settings, then the material's parameters from ``PARAMS``."""
    dense = dict(density="compact", hide_details=True)
    v.VSelect(
        label="integrator", v_model=("integrator",), items=("integrators",), classes="lab-integrator", **dense
    )
    v.VSelect(label="shading", v_model=("shading",), items=("shadings",), classes="lab-shading", **dense)
    v.VSelect(
        label="resolution", v_model=("resolution",), items=("resolutions",), classes="lab-resolution", **dense
    )
    with v.VRow(dense=True, classes="ma-0"):
        for term in TERMS:
            v.VCheckbox(label=term, v_model=(f"term_{term}",), classes=f"lab-term-{term}", **dense)
    v.VSelect(
        label="side by side",
        v_model=("compare",),
        items=(
            "[{title: 'off', value: 'none'}, {title: 'other material', value: 'material'}, "
            "{title: 'raster / path', value: 'path'}]",
        ),
        classes="lab-compare",
        **dense,
    )
    v.VSelect(
        label="other material",
        v_model=("compare_model",),
        items=("models",),
        v_show="compare === 'material'",
        classes="lab-compare-model",
        **dense,
    )
    for j in movable_lights(lab.scene):
        kind = lab.scene.lights[j].kind
        for angle, lo, hi in (("azimuth", -180.0, 180.0), ("elevation", -90.0, 90.0)):
            v.VSlider(
                v_model=(_light_var(j, angle),),
                label=f"{kind} light {j} {angle}",
                min=lo,
                max=hi,
                step=1.0,
                thumb_label=True,
                classes=f"lab-light lab-light-{j}-{angle}",
                **dense,
            )
    v.VDivider(classes="my-2")
    v.VSelect(label="material", v_model=("material",), items=("materials",), classes="lab-material", **dense)
    v.VSelect(label="model or preset", v_model=("model",), items=("models",), classes="lab-model", **dense)
    for model, params in lab.params.items():
        if model == "measured":
            continue
        with v.VSheet(v_if=f"model === '{model}'", classes=f"lab-params-{model}"):
            for p in params + lab.common:
                _param_control(v, model, p, dense)
    apply_spec = "trigger('lab_apply_spec', [spec_text])"
    with v.VRow(dense=True, classes="ma-0 mt-2 align-center"):
        v.VTextField(
            label="material spec (JSON, Enter applies)",
            v_model=("spec_text",),
            classes="lab-spec-text",
            keydown_enter=apply_spec,
            __events=[("keydown_enter", "keydown.enter")],
            **dense,
        )
        v.VBtn("apply", classes="lab-apply-spec ml-1", size="small", click=apply_spec)


def _param_control(v, model: str, p, dense: dict) -> None:
    from ..brdf.presets import PRESETS

    css = f"lab-param lab-param-{p.name}"
    if p.kind == "rgb":
        label = p.name
        if p.name == "ka":
            v.VCheckbox(
                label="ka (else the model's)", v_model=(_var(model, "use_ka"),), classes="lab-use-ka", **dense
            )
        for c, channel in enumerate("rgb"):
            v.VSlider(
                v_model=(_var(model, p.name, c),),
                label=f"{label} {channel}",
                min=p.lo,
                max=p.hi,
                step=0.01,
                thumb_label=True,
                classes=f"{css} lab-param-{p.name}-{c}",
                disabled=(f"!{_var(model, 'use_ka')}",) if p.name == "ka" else False,
                **dense,
            )
    elif p.kind == "number":
        anisotropic = _var(model, "anisotropic")
        if p.name == "alpha_u":
            v.VCheckbox(
                label="anisotropic (alpha_u, alpha_v)",
                v_model=(anisotropic,),
                classes="lab-anisotropic",
                **dense,
            )
        if p.name in ANISOTROPIC_ALPHAS:
            shown = {"disabled": (f"!{anisotropic}",)}
        elif p.name == "alpha":
            shown = {"disabled": (anisotropic,)}
        else:
            shown = {}
        top = p.hi if p.hi is not None else p.soft_hi
        v.VSlider(
            **shown,
            v_model=(_var(model, p.name),),
            label=p.name,
            min=p.lo if p.lo is not None else 0.0,
            max=top,
            step=(top - (p.lo or 0.0)) / 200.0,
            thumb_label=True,
            classes=css,
            **dense,
        )
    elif p.kind == "flag":
        v.VCheckbox(label=p.name, v_model=(_var(model, p.name),), classes=css, **dense)
    elif p.kind == "choice":
        v.VSelect(
            label=p.name, v_model=(_var(model, p.name),), items=(list(p.choices),), classes=css, **dense
        )
    elif p.kind == "fresnel":
        choices = [FRESNEL_AS_GIVEN, "none"] + sorted({q.name for q in PRESETS.values()})
        v.VSelect(label=p.name, v_model=(_var(model, p.name),), items=(choices,), classes=css, **dense)
