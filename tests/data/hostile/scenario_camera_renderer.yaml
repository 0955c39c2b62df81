# expect: exit 2 camera.renderer: expected one of
camera: {renderer: ospray}
