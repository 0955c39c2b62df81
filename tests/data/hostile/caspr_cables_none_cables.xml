<?xml version="1.0" encoding="utf-8"?>
<cables default_cable_set="original">
  <cable_set id="original">
  </cable_set>
</cables>
