"""The Solve panel: settings, the Solve button, and the last solve's costs and convergence.

``draw()`` reads ``Scene.video_sprites`` (its ``costs`` rows are written by the
scene layer when a solve ends or a solution is loaded).
"""

import textwrap

import bpy

from ..scene.solve import REFUSED


def _wrap(text, width=48):
    """A long message as panel-sized lines (labels do not wrap)."""
    return textwrap.wrap(text, width) or [""]


def costs_heading(settings):
    """The lines above the cost rows: the total, and whether the rows are an earlier solve's.

    After a refused solve (``solve_stopped`` starts with
    :data:`scene.solve.REFUSED`) the rows are the last solve's, not the
    scene's as it is now: the heading says so and names why this one was refused.

    Returns
    -------
    list of (str, str)
        ``(text, icon)`` per line.
    """
    unmet = sum(1 for c in settings.costs if c.unmet)
    if settings.solve_stopped.startswith(REFUSED):
        why = settings.solve_stopped[len(REFUSED):]
        lines = [(f"From the last solve (total {settings.total_cost:.5g}),", "TIME")]
        lines += [(line, "BLANK1") for line in _wrap(f"before this Solve was refused: {why}")]
        return lines
    head = f"Total cost {settings.total_cost:.5g}"
    if settings.solve_stopped == "cancelled":
        head += " (stopped early)"
    lines = [(head, "ERROR" if unmet else "CHECKMARK")]
    if unmet:
        lines.append((f"{unmet} unmet: select a row to see why", "NONE"))
    return lines


class VSPRITES_UL_costs(bpy.types.UIList):
    """One row per cost term: met or not, what it is, its cost (greyed when from before a refused solve)."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.active = not data.solve_stopped.startswith(REFUSED)
        row.label(text=item.name, icon="ERROR" if item.unmet else "CHECKMARK")
        row.label(text=f"{item.cost:.4g}")


class VSPRITES_PT_solve(bpy.types.Panel):
    """Solve every actor; costs per constraint; the convergence curve."""

    bl_idname = "VSPRITES_PT_solve"
    bl_label = "Solve"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Video Sprites"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.video_sprites
        job = context.window_manager.video_sprites_job
        col = layout.column(align=True)
        col.use_property_split = True
        col.prop(settings, "seed")
        col.prop(settings, "time_limit")
        col.prop(settings, "patience")
        col.prop(settings, "start")
        col.prop(settings, "selected_only")
        row = layout.row()
        row.scale_y = 1.4
        row.enabled = not job.running
        row.operator("video_sprites.solve", icon="PLAY")
        if job.running and job.label == "Solve":
            layout.label(text=f"{job.progress * 100:.0f}%  {job.message}  (Esc stops, keeps the best)")
        if job.error and job.error_label == "Solve":
            box = layout.box()
            box.alert = True
            for i, line in enumerate(_wrap(job.error)):
                box.label(text=line, icon="ERROR" if i == 0 else "BLANK1")
        row = layout.row(align=True)
        row.operator("video_sprites.export_spec", icon="EXPORT")
        row.operator("video_sprites.load_solution", icon="IMPORT")

        if settings.total_cost < 0 or not settings.costs:
            return
        box = layout.box()
        for text, icon in costs_heading(settings):
            box.label(text=text, icon=icon)
        box.template_list("VSPRITES_UL_costs", "", settings, "costs", settings, "active_cost", rows=4)
        if 0 <= settings.active_cost < len(settings.costs):
            c = settings.costs[settings.active_cost]
            col = box.column(align=True)
            col.label(text=f"{c.kind} of {c.actors}")
            if c.unmet and c.reason:
                # The reason names the lever that helps; labels do not wrap.
                for i, line in enumerate(_wrap(c.reason)):
                    col.label(text=line, icon="INFO" if i == 0 else "BLANK1")
            op = col.operator("video_sprites.select_constraint", text="Select in Scene", icon="RESTRICT_SELECT_OFF")
            op.uid = c.uid
            op.actor = c.actors.split(", ")[0] if c.actors else ""
        image = bpy.data.images.get(settings.convergence_image) if settings.convergence_image else None
        if image is not None:
            box.label(text="Convergence (cost over seconds)")
            box.template_icon(icon_value=box.icon(image), scale=6.0)


classes = (VSPRITES_UL_costs, VSPRITES_PT_solve)
