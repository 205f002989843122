# yamllint settings for deploy/ (lint.sh): the defaults, but long lines (queries, URLs) pass.
extends: default
rules:
  line-length: disable
  document-start: disable
  truthy:
    check-keys: false
  comments:
    min-spaces-from-content: 1
  anchors:
    forbid-undeclared-aliases: true
    forbid-duplicated-anchors: true
    forbid-unused-anchors: true
