# expect: XML DTDs (<!DOCTYPE ...>) are not allowed in scene files
# a Mitsuba XML scene with 9 nested entities x 9 references (the XML billion laughs): refused by defusedxml
experiment: bad
resolution: 16
scenes:
  - scenes/xml-entity-bomb.xml
renderers: [embree]
samplers: [random]
spp: [1, 2]
seeds: 2
reference: {spp: 64, batches: 4}
