"""Setting a bpy camera and the render to one point of the camera-configuration matrix (shared by the bpy tests)."""


def configure_camera(scene, obj, fit, res, shift, aspect, pct, kind, *, lens_mm, ortho_scale, sensor_mm):
    """Sensor fit, PERSP/ORTHO, lens, ortho scale, sensor (w, h) in mm, shift, resolution, pixel aspect, %."""
    cam, render = obj.data, scene.render
    cam.sensor_fit, cam.type, cam.lens, cam.ortho_scale = fit, kind, lens_mm, ortho_scale
    cam.sensor_width, cam.sensor_height = sensor_mm
    cam.shift_x, cam.shift_y = shift
    render.resolution_x, render.resolution_y = res
    render.pixel_aspect_x, render.pixel_aspect_y = aspect
    render.resolution_percentage = pct
