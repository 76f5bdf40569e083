# expect: XML DTDs (<!DOCTYPE ...>) are not allowed in scene files
# a Mitsuba XML scene whose entity reads /etc/passwd: refused by defusedxml
experiment: bad
resolution: 16
scenes:
  - scenes/xml-external-entity.xml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
