# A document's code must be the example file, verbatim (-DDOC=..., -DCODE=..., relative to SOURCE).
file(READ ${SOURCE}/${DOC} doc)
file(READ ${SOURCE}/${CODE} code)
string(FIND "${doc}" "${code}" pos)
if(pos LESS 0)
  message(FATAL_ERROR "${DOC}'s code differs from ${CODE}")
endif()
